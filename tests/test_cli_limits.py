"""Out-of-range command-line values are errors that name the flag and the allowed range, the limits
are the ones the library itself checks (EnvConfig, PPOConfig, the renderer), and --help states them."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from tipcue import EnvConfig
from tipcue.cli import build_parser, main
from tipcue.demo import run_demo
from tipcue.rl.config import make_config

ROOT = Path(__file__).resolve().parent.parent


def _script(name: str):
    spec = importlib.util.spec_from_file_location(f"train_{name}", ROOT / "train" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _refused(capsys, parse, argv) -> str:
    """``parse(argv)`` exits 2; the last line of its error."""
    with pytest.raises(SystemExit) as exit_:
        parse(argv)
    assert exit_.value.code == 2
    return capsys.readouterr().err.strip().splitlines()[-1]


@pytest.mark.parametrize("argv, flag, allowed", [
    (["demo", "--episode-orbits", "-1"], "--episode-orbits", "a number in [0, 100] orbits"),
    (["demo", "--sats", "10001"], "--sats", "an integer in 1-10000"),
    (["demo", "--rate", "0"], "--rate", "a number in (0, 100000] targets/h"),
    (["rollout", "--orbits", "0"], "--orbits", "a number in (0, 100] orbits"),
    (["rollout", "--orbits", "nan"], "--orbits", "a number in (0, 100] orbits"),
    (["rollout", "--seed", "-1"], "--seed", "an integer >= 0"),
    (["rollout", "--sats", "2.5"], "--sats", "an integer in 1-10000"),
    (["render", "--width", "8"], "--width", "an integer in 16-4096"),
    (["render", "--fps", "1000"], "--fps", "a number in (0, 240]"),
    (["bench", "--sats", "1", "0"], "--sats", "an integer in 1-10000"),
    (["bench", "--rates", "-5"], "--rates", "a number in (0, 100000] targets/h"),
])
def test_tipcue_refuses_out_of_range_values(capsys, argv, flag, allowed):
    last = _refused(capsys, main, argv)
    assert last.startswith(f"tipcue {argv[0]}: error: argument {flag}") and f"must be {allowed}, got" in last


@pytest.mark.parametrize("name, argv, flag, allowed", [
    ("ppo", ["--lr", "0"], "--lr", "a number > 0"),
    ("ppo", ["--gamma", "1.5"], "--gamma", "a number in (0, 1]"),
    ("ppo", ["--workers", "-1"], "--workers", "an integer >= 0"),
    ("ppo", ["--n-satellites", "0"], "--n-satellites", "an integer in 1-10000"),
    ("ppo", ["--episode-orbits", "200"], "--episode-orbits", "a number in (0, 100] orbits"),
    ("bc", ["--out", "x.pt", "--episodes", "0"], "--episodes", "an integer >= 1"),
    ("bc", ["--out", "x.pt", "--n-satellites", "10001"], "--n-satellites", "an integer in 1-10000"),
    ("evaluate", ["--policies", "greedy", "--sats", "20000"], "--sats", "an integer in 1-10000"),
    ("evaluate", ["--policies", "greedy", "--first-seed", "-3"], "--first-seed", "an integer >= 0"),
])
def test_the_training_scripts_refuse_out_of_range_values(capsys, name, argv, flag, allowed):
    parser = _script(name).build_parser() if name != "evaluate" else None
    parse = parser.parse_args if parser is not None else _script(name).main
    last = _refused(capsys, parse, argv)
    assert f"error: argument {flag}: must be {allowed}, got" in last


def test_the_limits_are_envconfigs_at_both_ends():
    """The command line takes what EnvConfig takes and refuses what it refuses, at the boundaries."""
    parse = build_parser().parse_args
    for sats in (1, 10000):
        EnvConfig(n_satellites=sats, constellation="walker")
        assert parse(["rollout", "--sats", str(sats)]).sats == sats
    for sats in (0, 10001):
        with pytest.raises(ValueError, match="n_satellites"):
            EnvConfig(n_satellites=sats)
        with pytest.raises(SystemExit):
            parse(["rollout", "--sats", str(sats)])
    EnvConfig(episode_orbits=100.0)
    assert parse(["rollout", "--orbits", "100"]).orbits == 100.0
    with pytest.raises(ValueError, match="episode_orbits"):
        EnvConfig(episode_orbits=100.5)
    assert parse(["demo", "--episode-orbits", "0"]).episode_orbits == 0.0  # the demo's "skip the episode"


def test_the_library_refuses_what_the_command_line_refuses():
    with pytest.raises(ValueError, match=r"EnvConfig.episode_orbits must be in \(0.0, 100.0\] orbits, got -1"):
        run_demo(n_orbits=0.1, episode_orbits=-1, picture=None)
    with pytest.raises(ValueError, match=r"PPOConfig.lr must be in \(0.0, inf\), got 0"):
        make_config("toy", lr=0)
    with pytest.raises(ValueError, match=r"PPOConfig.n_satellites must be an int in \[1, 10000\], got 0"):
        make_config("smoke", n_satellites=0)


def test_help_states_the_limits(capsys):
    for argv, expected in ((["demo", "--help"], ["number of satellites, 1-10000", "[0, 100] orbits (default 2; 0 skips"]),
                           (["rollout", "--help"], ["episode seed, >= 0", "(0, 100000] targets/h"]),
                           (["render", "--help"], ["frame width [px], 16-4096", "(0, 240]"])):
        with pytest.raises(SystemExit):
            main(argv)
        text = " ".join(capsys.readouterr().out.split())
        for part in expected:
            assert part in text, (argv, part)
    ppo_help = " ".join(_script("ppo").build_parser().format_help().split())
    assert "number of satellites (toy: number of agents); 1-10000" in ppo_help
    assert "discount rate per simulated second; (0, 1]" in ppo_help
