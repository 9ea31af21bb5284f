"""PPO on the toy async env learns; the multi-process path and the CLI work."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from tipcue.rl.config import PRESETS, make_config
from tipcue.rl.envs import make_parallel_env
from tipcue.rl.evaluate import model_act_fn, random_act_fn, run_episodes
from tipcue.rl.plotting import plot_learning_curve, read_scalar
from tipcue.rl.ppo import PPOTrainer, env_options
from tipcue.rl.toy import ToyConfig, oracle_rate, random_rate

ROOT = Path(__file__).resolve().parent.parent


# threads=1 in these runs: the PPO updates of a 64 x 64 net gain nothing from a second torch thread,
# and on a loaded 2-core machine its spinning made them ~3x slower (the same learning curve either way).
@pytest.mark.slow
def test_short_toy_training_beats_random(tmp_path):
    cfg = make_config(
        "toy", workers=0, total_frames=12_288, frames_per_batch=1024, run_dir=str(tmp_path),
        progress=False, loggers="csv", checkpoint_every=0, seed=0, threads=1,
    )
    trainer = PPOTrainer(cfg)
    summary = trainer.run()
    assert summary["counters"]["iteration"] == 12
    env = make_parallel_env(cfg.env, env_options(cfg))
    trained = run_episodes(env, model_act_fn(trainer.model), 20, seed=1000)
    rand = run_episodes(env, random_act_fn(1000), 20, seed=1000)
    r_trained = np.mean([e["reward_rate"] for e in trained])
    r_random = np.mean([e["reward_rate"] for e in rand])
    toy = ToyConfig()
    gain = (1 + toy.relay)  # team reward per agent-second includes relays
    r_opt = gain * oracle_rate(toy, n_samples=50_000)
    # random matches its analytic rate; training closes a clear part of the gap to the optimum
    assert abs(r_random - gain * random_rate(toy, n_samples=50_000)) < 0.1 * r_random
    print(f"reward rate: trained {r_trained:.3f} random {r_random:.3f} optimum {r_opt:.3f}")
    assert r_trained > r_random + 0.4 * (r_opt - r_random), (r_trained, r_random, r_opt)
    # the learning curve is logged and plotted
    steps, values = read_scalar(tmp_path, "episode/reward_mean")
    assert len(steps) >= 10 and np.all(np.diff(steps) > 0)
    assert values[-3:].mean() > values[:2].mean()
    png = plot_learning_curve(tmp_path)
    assert png is not None and png.stat().st_size > 10_000


@pytest.mark.slow  # starts 2 worker processes
def test_multiprocess_collection_runs(tmp_path):
    cfg = make_config(
        "toy", workers=2, total_frames=1024, frames_per_batch=512, run_dir=str(tmp_path),
        progress=False, loggers="csv", checkpoint_every=0, threads=1,
    )
    trainer = PPOTrainer(cfg)
    summary = trainer.run()
    c = summary["counters"]
    assert c["iteration"] == 2 and c["frames"] == 1024 and c["decisions"] > 1024
    assert all(torch.isfinite(p).all() for p in trainer.model.parameters())
    # two envs, three agents each: six lanes in the sequencer's carry
    assert trainer.sequencer.carry.shape == (6,)


@pytest.mark.slow  # starts 2 worker processes
@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="reads the workers' environment from /proc")
def test_collector_workers_start_with_passive_openmp_and_this_process_keeps_its_environment(tmp_path, monkeypatch):
    """The workers' libgomp must sleep, not spin, between policy forwards (tipcue.rl.collectors:
    spinning took 3/4 of a 2-core collection); a user's own OMP_WAIT_POLICY wins."""
    import os

    def worker_setting(trainer):
        collection = trainer.make_collector()
        try:
            found = []
            for proc in collection.collector.procs:
                fields = Path(f"/proc/{proc.pid}/environ").read_bytes().split(b"\0")
                found.append({k: v for k, _, v in (f.decode().partition("=") for f in fields if f)}.get("OMP_WAIT_POLICY"))
            return found
        finally:
            collection.close()

    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    cfg = make_config("toy", workers=2, total_frames=512, frames_per_batch=256, run_dir=str(tmp_path),
                      progress=False, loggers="csv", checkpoint_every=0, threads=1)
    assert worker_setting(PPOTrainer(cfg)) == ["PASSIVE", "PASSIVE"]
    assert "OMP_WAIT_POLICY" not in os.environ  # restored once the workers have started
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    assert worker_setting(PPOTrainer(cfg)) == ["ACTIVE", "ACTIVE"]
    assert os.environ["OMP_WAIT_POLICY"] == "ACTIVE"


@pytest.mark.slow  # two runs of train/ppo.py in subprocesses
def test_cli_help_and_presets():
    out = subprocess.run(
        [sys.executable, str(ROOT / "train" / "ppo.py"), "--help"],
        capture_output=True, text=True, check=True, timeout=120,
    ).stdout
    for flag in ("--preset", "--resume", "--workers", "--backend", "--reward-at-end", "--hidden"):
        assert flag in out
    out = subprocess.run(
        [sys.executable, str(ROOT / "train" / "ppo.py"), "--preset", "ring6", "--lr", "1e-4",
         "--env-option", "comm='none'", "--print-config"],
        capture_output=True, text=True, check=True, timeout=120,
    ).stdout
    cfg = json.loads(out)
    assert cfg["lr"] == 1e-4 and cfg["gamma"] == 0.995 and cfg["hidden"] == [2048, 2048]
    assert cfg["n_satellites"] == 6 and cfg["constellation"] == "ring"
    assert cfg["target_rate_per_hour"] is None and cfg["episode_orbits"] == 15.0
    assert cfg["env_options"] == {"comm": "none"}
    for name in ("ring6", "ring12", "string3", "string6"):
        p = PRESETS[name]
        assert p["lr"] == 3e-5 and p["hidden"] == (2048, 2048) and p["env"] == "tipcue"
    assert PRESETS["string3"]["constellation"] == "string" and PRESETS["string3"]["n_satellites"] == 3
    assert PRESETS["ring12"]["n_satellites"] == 12


@pytest.mark.slow  # starts Ray and two actors
def test_ray_collection_on_a_local_ray(tmp_path):
    """TorchRL RayCollector on a local one-node Ray (ray comes with the test extra; the two-node
    cluster is tests/test_ray_cluster.py)."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": str(ROOT)}})
    try:
        cfg = make_config(
            "toy", backend="ray", ray_collectors=2, ray_memory_gb=0.5, frames_per_batch=512,
            total_frames=1024, run_dir=str(tmp_path), progress=False, loggers="csv",
            checkpoint_every=0, threads=1,
        )
        trainer = PPOTrainer(cfg)
        summary = trainer.run()
    finally:
        ray.shutdown()
    assert summary["counters"]["iteration"] == 2 and summary["counters"]["decisions"] > 1024
    assert trainer.sequencer.carry.shape == (6,)  # 2 remote envs x 3 agents


def test_real_env_training_step_and_checkpoint_policy(tmp_path):
    """One PPO batch on the real env and its checkpoint as a tipcue policy."""
    from tipcue.rl.checkpoint import policy_loader

    cfg = make_config(
        "smoke", workers=0, n_satellites=3, episode_orbits=0.5, hidden=(32, 32), epochs=1,
        frames_per_batch=256, total_frames=256, run_dir=str(tmp_path), progress=False,
        loggers="csv", checkpoint_every=0,
    )
    trainer = PPOTrainer(cfg)
    summary = trainer.run()
    assert summary["counters"]["decisions"] > 0
    assert trainer.model.obs_dim == 12 + 7 * 32 and trainer.model.n_actions == 33
    policy = policy_loader(str(tmp_path), 32, None)
    obs = np.random.default_rng(0).normal(size=(4, 236)).astype(np.float32)
    mask = np.zeros((4, 33), np.int8)
    mask[:, -1] = 1
    mask[0, 3] = 1
    acts = policy(obs, {"action_mask": mask})
    assert acts.shape == (4,) and all(mask[i, a] for i, a in enumerate(acts))
    with pytest.raises(ValueError, match="observations"):
        policy_loader(str(tmp_path), 16, None)
