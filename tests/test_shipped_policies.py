"""Trained policies shipped in the package: export from a checkpoint, load by name, refuse a
mismatched env; every shipped policy loads from an installed wheel and plays an episode."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import tipcue
from tipcue.policies import make_policy, registry
from tipcue.rl.bc import clone, collect_teacher_data, save_cloned
from tipcue.rl.config import make_config
from tipcue.rl.shipped import export_policy, load_shipped
from tipcue.rollout import run_episode

REPO = Path(__file__).resolve().parents[1]
ENV = dict(constellation="ring", n_satellites=2, target_rate_per_hour=1000.0, episode_orbits=0.3, n_obs_targets=8)


@pytest.fixture(scope="module")
def teacher_data():
    return collect_teacher_data(ENV, make_policy("greedy", 8), n_episodes=2, seed=1)


@pytest.fixture(scope="module", params=["mlp", "slots"])
def exported(request, teacher_data, tmp_path_factory):
    """A tiny clone of each network kind, exported as the shipped policies are."""
    arch = request.param
    out = tmp_path_factory.mktemp(f"trained-{arch}")
    model, _ = clone(teacher_data, hidden=(32, 32), epochs=3, seed=0, policy_arch=arch)
    cfg = make_config("smoke", **ENV, hidden=(32, 32), policy_arch=arch)
    ck = save_cloned(out / "bc.pt", model, cfg, {"teacher": "greedy"})
    pt, js = export_policy(ck, out, "tiny-test", {"description": "test policy"})
    return model, pt, js


def test_exported_policy_acts_as_the_checkpoint_and_is_small(exported):
    model, pt, js = exported
    card = json.loads(js.read_text())
    assert card["requires"] == {"n_obs_targets": 8, "observation": "paper"} and card["network"]["hidden"] == [32, 32]
    assert card["network"]["policy_arch"] == model.meta()["policy_arch"]
    policy = load_shipped(js, 8)
    env = tipcue.parallel_env(**ENV)
    obs, infos = env.reset(seed=4)
    o = np.stack([obs[a]["observation"] for a in env.agents])
    m = np.stack([obs[a]["action_mask"] for a in env.agents])
    import torch

    expect = model.act(torch.as_tensor(o), torch.as_tensor(m).bool(), deterministic=True).numpy()
    np.testing.assert_array_equal(policy(o, {"action_mask": m}), expect)
    assert pt.stat().st_size < 200_000  # weights only: no optimizer, no value net


def test_mismatched_env_is_refused_with_the_settings_it_needs(exported):
    _, _, js = exported
    with pytest.raises(ValueError, match=r"needs EnvConfig\(n_obs_targets=8\)"):
        load_shipped(js, 32)
    policy = load_shipped(js)
    with pytest.raises(ValueError, match=r"EnvConfig\(n_obs_targets=8, observation='paper'\)"):
        policy(np.zeros((1, 12 + 7 * 32), np.float32), {"action_mask": np.ones((1, 33), np.int8)})
    # The plus observation has the same N but a longer vector: refused with the same message.
    with pytest.raises(ValueError, match=r"observation='paper'"):
        policy(np.zeros((1, 12 + 7 * 8 + 4 + 8), np.float32), {"action_mask": np.ones((1, 9), np.int8)})


def test_registry_registers_every_card_in_the_trained_folder(exported, monkeypatch):
    _, _, js = exported
    monkeypatch.setattr(registry, "TRAINED_DIR", js.parent)
    registry._register_shipped()
    try:
        assert "tiny-test" in registry.shipped_policies()
        # requirements are checked, not applied: the env keeps the N the user chose
        assert registry.policy_env_overrides("tiny-test") == {}
        cfg = registry.config_for("tiny-test", tipcue.EnvConfig(n_satellites=2))
        assert cfg.n_obs_targets == 32
        policy = make_policy("tiny-test", 8)
        assert policy.requires == {"n_obs_targets": 8, "observation": "paper"}
        assert run_episode(tipcue.parallel_env(**ENV), policy, seed=0)["decisions"] > 0
        with pytest.raises(ValueError, match="n_obs_targets"):
            make_policy("tiny-test", 32)
    finally:
        registry.unregister("tiny-test")
