"""The package installs as a wheel that carries its MJCF models, and its console script works."""

import json
import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import tipcue
from tipcue import assets
from tipcue.orbit.constants import OMEGA_EARTH_RAD_S

REPO = Path(__file__).resolve().parents[1]
TIPCUE = str(Path(sys.executable).parent / "tipcue")  # the console script of this environment


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation", "-q", "-w", str(out)],
        check=True,
    )
    (whl,) = out.glob("tipcue-*.whl")
    return whl


def test_wheel_ships_every_model_as_package_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    models = sorted(p.name for p in (REPO / "models").glob("*.xml"))
    assert "satellite.xml" in models
    for name in models:
        assert f"tipcue/models/{name}" in names
    assert "tipcue/orbit/propagator.py" in names
    assert any(n.endswith("entry_points.txt") for n in names)


def test_models_are_found_from_an_unpacked_wheel(wheel, tmp_path):
    zipfile.ZipFile(wheel).extractall(tmp_path / "site")
    code = "import tipcue, tipcue.assets as a; print(tipcue.__file__); print(a.model_path('satellite.xml'))"
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "site"))
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True, check=True)
    module_file, model_file = out.stdout.split()
    assert Path(module_file).is_relative_to(tmp_path / "site")
    assert Path(model_file) == tmp_path / "site" / "tipcue" / "models" / "satellite.xml"


def test_models_are_found_from_the_checkout():
    assert assets.model_path() == REPO / "models" / "satellite.xml"
    with pytest.raises(FileNotFoundError, match="available"):
        assets.model_path("no_such_model.xml")


@pytest.mark.slow  # three runs of the console script
def test_console_script_version_and_help():
    out = subprocess.run([TIPCUE, "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"tipcue {tipcue.__version__}"
    helptext = subprocess.run([TIPCUE, "--help"], capture_output=True, text=True, check=True).stdout
    assert "demo" in helptext
    bad = subprocess.run([TIPCUE, "demo", "--sats", "0"], capture_output=True, text=True)
    assert bad.returncode == 2 and "an integer in 1-10000" in bad.stderr


@pytest.mark.slow  # the demo in a subprocess: a 4-orbit ground track, a picture and short episodes
def test_demo_ground_track_facts_agree_with_physics(tmp_path):
    picture = tmp_path / "constellation.png"
    out = subprocess.run(
        [TIPCUE, "demo", "--constellation", "string", "--sats", "3", "--orbits", "4", "--json", "--episode-orbits", "0.2",
         "--picture", str(picture)],
        capture_output=True, text=True, check=True,
    )
    assert picture.stat().st_size > 10_000 and picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads(out.stdout)
    facts = doc["ground_track"]
    assert facts["n_satellites"] == 3
    from tipcue.demo import default_demo_policies

    assert set(doc["episodes"]) == set(default_demo_policies()) >= {"greedy", "random"}
    for sat in facts["satellites"]:
        assert sat["max_abs_lat_deg"] == pytest.approx(60.0, abs=0.1)
        # Node regression: J2 secular theory (-1.5 n J2 (R/a)^2 cos i) within 2 %.
        assert sat["raan_rate_deg_per_day"] == pytest.approx(sat["raan_rate_j2_theory_deg_per_day"], rel=0.02)
        # The track moves west by (omega_E - RAAN rate) x nodal period each orbit.
        shift = math.degrees((OMEGA_EARTH_RAD_S - math.radians(sat["raan_rate_deg_per_day"]) / 86400) * sat["nodal_period_s"])
        assert sat["westward_shift_per_orbit_deg"] == pytest.approx(shift, abs=1e-3)


@pytest.mark.slow  # numba compiles the kernels afresh in the unpacked wheel (~40 s of CPU)
def test_every_shipped_policy_loads_from_an_installed_wheel_and_plays(wheel, tmp_path):
    """The trained policies ship in the wheel (weights + card + model card) and, from the unpacked
    wheel alone, load by name, play an episode and refuse a mismatched env."""
    from tipcue.policies.registry import TRAINED_DIR, shipped_policies

    shipped = shipped_policies()
    assert "ring6" in shipped  # the best Ring-6 policy ships with the package
    names = set(zipfile.ZipFile(wheel).namelist())
    for name in shipped:
        card = json.loads((TRAINED_DIR / f"{name}.json").read_text())
        for f in (card["weights"], f"{name}.json", f"{name}.md"):
            assert f"tipcue/policies/trained/{f}" in names, f
        assert (TRAINED_DIR / card["weights"]).stat().st_size < 5_000_000
    zipfile.ZipFile(wheel).extractall(tmp_path / "site")
    code = """
import json, tipcue
from tipcue.policies import make_policy, config_for
from tipcue.policies.registry import shipped_policies, TRAINED_DIR
from tipcue.rollout import run_episode
out = {"dir": str(TRAINED_DIR), "ok": [], "refused": []}
for name in shipped_policies():
    policy = make_policy(name, 32, seed=0)
    env = tipcue.parallel_env(config_for(name, tipcue.EnvConfig(n_satellites=2, episode_orbits=0.3,
                                                                 target_rate_per_hour=1000.0), policy))
    m = run_episode(env, policy, seed=1)
    out["ok"].append([name, m["total_reward"] >= 0.0 and m["decisions"] > 0])
    try:
        make_policy(name, 8)
    except ValueError as exc:
        out["refused"].append([name, str(exc)])
print(json.dumps(out))
"""
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "site"))
    res = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True,
                         check=True)
    doc = json.loads(res.stdout.strip().splitlines()[-1])
    assert Path(doc["dir"]).is_relative_to(tmp_path / "site")
    assert sorted(n for n, ok in doc["ok"] if ok) == shipped
    assert sorted(n for n, msg in doc["refused"] if "n_obs_targets=32" in msg) == shipped
