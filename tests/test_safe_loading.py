"""Safe loading: a checkpoint from someone else cannot run code (the env states it holds are unpickled
through an allow-list), and a missing or damaged file gives one line that names it and says what was
expected, at every command line that reads one."""

from __future__ import annotations

import io
import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from tipcue.rl import safe_pickle
from tipcue.rl.adapter import AsyncMultiAgentEnv, check_collection_state
from tipcue.rl.checkpoint import LoadError, load_checkpoint, save_checkpoint
from tipcue.rl.config import make_config
from tipcue.rl.envs import EnvFactory
from tipcue.rl.ppo import PPOTrainer

ROOT = Path(__file__).resolve().parent.parent


class _Call:
    """Pickles as ``func(*args)``: what a crafted env state would hold."""

    def __init__(self, func, *args):
        self.func, self.args = func, args

    def __reduce__(self):
        return self.func, self.args


def _payloads(marker: Path) -> dict[str, bytes]:
    """Pickles that would create ``marker`` (or run other code) when loaded with pickle.loads."""
    touch = f"open({str(marker)!r}, 'w').close()"
    dotted = (  # protocol 4: module 'tipcue.rl.ppo', name 'os.system' (a dotted name through a tipcue module)
        b"\x80\x04\x8c\rtipcue.rl.ppo\x94\x8c\tos.system\x94\x93\x94"
        + b"\x8c" + bytes([len(f"touch {marker}")]) + f"touch {marker}".encode() + b"\x94\x85\x94R\x94."
    )
    return {
        "os.system": pickle.dumps(_Call(os.system, f"touch {marker}")),
        "builtins.exec": pickle.dumps(_Call(exec, touch)),
        "builtins.eval": pickle.dumps(_Call(eval, touch)),
        "subprocess.Popen": pickle.dumps(_Call(subprocess.Popen, ["touch", str(marker)])),
        "nested in a dict": pickle.dumps({"version": 1, "env": _Call(os.system, f"touch {marker}")}),
        "dotted name": dotted,
    }


def test_the_payloads_do_run_code_with_plain_pickle(tmp_path):
    """The test's own check that each payload is live: plain pickle.loads runs it."""
    for name, blob in _payloads(tmp_path / "m").items():
        marker = tmp_path / "m"
        marker.unlink(missing_ok=True)
        result = pickle.loads(blob)
        if isinstance(result, subprocess.Popen):
            result.wait(timeout=30)
        assert marker.exists(), name


@pytest.mark.parametrize("name", list(_payloads(Path("m"))))
def test_an_env_state_that_would_run_code_is_refused_unloaded(tmp_path, name):
    marker = tmp_path / "marker"
    blob = _payloads(marker)[name]
    with pytest.raises(safe_pickle.UnsafePickleError, match="an env state never holds: refused"):
        safe_pickle.loads(blob, "env state 0")
    with pytest.raises(ValueError, match="refused"):
        check_collection_state(blob)
    assert not marker.exists()


def test_a_vector_env_state_is_checked_env_by_env(tmp_path):
    marker = tmp_path / "marker"
    inner = _payloads(marker)["os.system"]
    outer = pickle.dumps({"vector_version": 1, "envs": [inner]})
    with pytest.raises(safe_pickle.UnsafePickleError, match=r"\(env 0\) refers to posix.system"):
        check_collection_state(outer, "env state 3")
    assert not marker.exists()


def test_a_damaged_env_state_is_a_clear_error():
    with pytest.raises(ValueError, match="env state 0 is not a readable env state"):
        safe_pickle.loads(pickle.dumps({"a": 1})[:-3], "env state 0")


KEYS = (("agents", "observation"), ("agents", "action_mask"), ("agents", "mask"), ("agents", "t"))


def _scan(env: AsyncMultiAgentEnv, td):
    """``td`` with every agent's action the scan (always legal), stepped."""
    td["agents", "action"] = torch.full((env.n_agents,), env.n_actions - 1)
    return env.step(td)["next"]


@pytest.mark.slow
def test_a_genuine_tipcue_env_state_loads_and_continues_the_same_episode():
    """Every global a real tipcue env's state holds is on the allow-list: restored through it, the env
    goes on exactly as the original does."""
    factory = EnvFactory("tipcue", {"n_satellites": 2, "episode_orbits": 2, "comm": "range",
                                    "comm_range_km": 3000.0, "knowledge": "oracle"}, seed=5)
    original = factory()
    td = original.reset()
    for _ in range(8):
        td = _scan(original, td)
    state = original.collection_state()
    check_collection_state(state)
    restored = factory.resuming(state)()
    td_r = restored.reset()  # restores the state: the original's last output
    for step in range(12):
        for key in KEYS:
            assert torch.equal(td_r[key], td[key]), (step, key)
        td, td_r = _scan(original, td), _scan(restored, td_r)
        assert torch.equal(td_r["agents", "reward"], td["agents", "reward"]), step


def _toy_checkpoint(run: Path) -> Path:
    """A genuine toy-env checkpoint with one collector env's state, taken between two batches."""
    cfg = make_config("toy", run_dir=str(run), workers=0, frames_per_batch=128, total_frames=256,
                      checkpoint_every=1, progress=False, loggers="csv", plot=False, eval_episodes=0)
    PPOTrainer(cfg).run(max_iterations=1)
    path = run / "checkpoint.pt"
    assert load_checkpoint(path)["collection"]["envs"]
    return path


def _run(*args, timeout=240) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=timeout)


def _assert_one_line_error(proc: subprocess.CompletedProcess, path) -> str:
    last = proc.stderr.strip().splitlines()[-1]
    assert proc.returncode != 0, proc.stderr
    assert "Traceback" not in proc.stderr and "weights_only=False" not in proc.stderr, proc.stderr
    assert str(path) in last, proc.stderr
    return last


def _craft(path: Path, blob: bytes) -> None:
    """Replace the first env state of checkpoint ``path`` by ``blob``."""
    state = torch.load(path, weights_only=True)
    state["collection"]["envs"][0] = torch.frombuffer(bytearray(blob), dtype=torch.uint8)
    save_checkpoint(path, state)
    assert torch.load(path, weights_only=True)  # the file itself loads with weights_only=True


@pytest.mark.slow
def test_resuming_a_crafted_checkpoint_is_refused_and_runs_nothing(tmp_path):
    run = tmp_path / "run"
    path = _toy_checkpoint(run)
    marker = tmp_path / "marker"
    _craft(path, _payloads(marker)["os.system"])
    proc = _run(str(ROOT / "train" / "ppo.py"), "--resume", str(run), "--no-progress")
    last = _assert_one_line_error(proc, path)
    assert "env state 0 refers to posix.system" in last and "refused" in last
    assert not marker.exists()

    _craft(path, _payloads(marker)["builtins.exec"])  # the library refuses it too, before any worker
    trainer = PPOTrainer(load_checkpoint_config(path), resume=run)
    with pytest.raises(LoadError, match=r"checkpoint.pt: env state 0 refers to builtins.exec"):
        trainer.run()
    assert not marker.exists()


def load_checkpoint_config(path: Path):
    from tipcue.rl.config import config_from_dict

    return config_from_dict({**load_checkpoint(path)["config"], "progress": False})


@pytest.mark.slow
def test_a_genuine_checkpoint_still_resumes(tmp_path):
    run = tmp_path / "run"
    _toy_checkpoint(run)
    resumed = PPOTrainer(make_config("toy", run_dir=str(run), workers=0, frames_per_batch=128, total_frames=256,
                                     checkpoint_every=1, progress=False, loggers="csv", plot=False),
                         resume=run)
    resumed.run()
    assert resumed.resume_note.startswith("exact resume")


# ------------------------------------------------------------------ missing and damaged files
def _damaged_files(tmp_path: Path) -> dict[str, Path]:
    files = {"missing": tmp_path / "nope.pt", "random bytes": tmp_path / "random.pt",
             "cut short": tmp_path / "cut.pt", "empty": tmp_path / "empty.pt",
             "foreign objects": tmp_path / "foreign.pt", "not a checkpoint": tmp_path / "plain.pt"}
    files["random bytes"].write_bytes(np.random.default_rng(0).bytes(2000))
    good = io.BytesIO()
    torch.save({"format_version": 1, "config": {}, "model_meta": {}, "model": {"w": torch.zeros(100)}}, good)
    files["cut short"].write_bytes(good.getvalue()[: len(good.getvalue()) // 2])
    files["empty"].write_bytes(b"")
    torch.save({"x": _Call(os.system, "true")}, files["foreign objects"])
    torch.save({"weights": torch.zeros(3)}, files["not a checkpoint"])
    return files


def test_a_missing_or_damaged_checkpoint_is_one_line_that_names_it(tmp_path):
    for kind, path in _damaged_files(tmp_path).items():
        with pytest.raises(LoadError) as err:
            load_checkpoint(path)
        message = str(err.value)
        assert message.startswith(f"{path}: ") and "\n" not in message, (kind, message)
        assert "expected a checkpoint of train/ppo.py" in message, (kind, message)
        assert "weights_only" not in message, (kind, message)
    with pytest.raises(LoadError, match=r"run/checkpoint.pt: no such file"):
        (tmp_path / "run").mkdir()
        load_checkpoint(tmp_path / "run")


def test_a_damaged_shipped_policy_is_one_line_that_names_it(tmp_path):
    from tipcue.rl.shipped import load_shipped

    card = tmp_path / "p.json"
    card.write_text(json.dumps({"name": "p", "format": "tipcue-policy-v1", "weights": "p.pt"}))
    with pytest.raises(LoadError, match=r"p.pt: no such file; expected the weights of policy 'p'"):
        load_shipped(card)
    (tmp_path / "p.pt").write_bytes(b"\x00" * 10)
    with pytest.raises(LoadError, match=r"p.pt: not readable"):
        load_shipped(card)
    card.write_text("{not json")
    with pytest.raises(LoadError, match=r"p.json: not readable \(JSONDecodeError"):
        load_shipped(card)


def test_damaged_teacher_data_is_one_line_that_names_it(tmp_path):
    from tipcue.rl.bc import TeacherData

    for name, content in (("random.npz", np.random.default_rng(1).bytes(500)), ("text.npz", b"hello")):
        (tmp_path / name).write_bytes(content)
        with pytest.raises(LoadError, match=rf"{name}: not readable .*expected teacher decisions"):
            TeacherData.load(tmp_path / name, {})
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(LoadError, match=r"other.npz: not readable \(KeyError"):
        TeacherData.load(tmp_path / "other.npz", {})
    with pytest.raises(LoadError, match=r"nope.npz: no such file"):
        TeacherData.load(tmp_path / "nope.npz", {})


@pytest.mark.slow
def test_the_command_lines_print_one_line_that_names_the_file(tmp_path):
    files = _damaged_files(tmp_path)
    bad, missing = files["random bytes"], files["missing"]
    (tmp_path / "bad.npz").write_bytes(b"not an npz")
    cases = [
        (["-m", "tipcue.cli", "rollout", "--policy", f"checkpoint:{missing}", "--orbits", "0.1"], missing),
        ([str(ROOT / "train" / "ppo.py"), "--resume", str(missing)], missing),
        ([str(ROOT / "train" / "ppo.py"), "--preset", "toy", "--workers", "0", "--init-from", str(bad),
          "--run-dir", str(tmp_path / "run"), "--no-progress"], bad),
        ([str(ROOT / "train" / "evaluate.py"), "--policies", "greedy", f"checkpoint:{bad}", "--episodes", "1"], bad),
        ([str(ROOT / "train" / "export_policy.py"), "--checkpoint", str(bad), "--name", "x", "--description", "x",
          "--out-dir", str(tmp_path / "out")], bad),
        ([str(ROOT / "train" / "bc.py"), "--teacher-data", str(tmp_path / "bad.npz"), "--out",
          str(tmp_path / "bc.pt")], tmp_path / "bad.npz"),
    ]
    for args, path in cases:
        proc = _run(*args)
        last = _assert_one_line_error(proc, path)
        assert "expected" in last, last
    assert not (tmp_path / "out").exists()
