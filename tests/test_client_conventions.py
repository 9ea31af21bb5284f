"""The conventions third-party clients rely on, each checked with the real client: PettingZoo's
render_test (and ``render_mode="human"``), ``np_random`` for SuperSuit's frame_skip_v0, and the
observation Box's true finite bounds (SuperSuit's normalize_obs_v0, Gymnasium's check_env)."""

from __future__ import annotations

import math
import os
import sys
import warnings
import xml.etree.ElementTree as ET

import gymnasium
import numpy as np
import pytest
from gymnasium.utils import seeding

import tipcue
from tipcue.env import ObservationOnlyParallelEnv, TipCueParallelEnv
from tipcue.env import observation as obs_def
from tipcue.env.parallel import display_available
from tipcue.policies import make_policy

SMALL = dict(n_satellites=3, episode_orbits=0.25, target_rate_per_hour=1000.0)
SCAN = 32  # the scan action with the default N = 32
x11_or_wayland = pytest.mark.skipif(
    sys.platform in ("darwin", "win32"), reason="macOS and Windows always have a desktop"
)


# ---------------------------------------------------------------------- rendering: PettingZoo's render_test, "human"
def _aec_env(render_mode=None):
    from pettingzoo.utils.conversions import parallel_to_aec

    env = tipcue.parallel_env(n_satellites=2, episode_orbits=0.05, render_mode=render_mode, render_interval_s=20.0)
    env.render_options.update(width=64, height=48)
    return parallel_to_aec(env)


@x11_or_wayland
def test_pettingzoo_render_test_passes(monkeypatch):
    from pettingzoo.test import render_test

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)

    render_test(_aec_env)  # builds the env with render_mode="human" first, then plays every listed mode
    # Headless, "human" is accepted but not listed as drawable here; the class lists every mode.
    assert _aec_env("human").metadata["render_modes"] == ["rgb_array", "rgb_array_list"]
    assert TipCueParallelEnv.metadata["render_modes"] == ["human", "rgb_array", "rgb_array_list"]


@x11_or_wayland
@pytest.mark.parametrize("view", ["parallel", "gym"])
def test_human_mode_without_a_display_fails_clearly(monkeypatch, view):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    make = tipcue.parallel_env if view == "parallel" else tipcue.make_gym_env
    env = make(n_satellites=2, episode_orbits=0.05, render_mode="human")  # accepted by EnvConfig
    # Human mode draws from reset() on (Gymnasium's convention); both say what is missing and what to use.
    for call in (env.reset, env.render):
        with pytest.raises(RuntimeError, match=r"no display is available.*render_mode='rgb_array'"):
            call()
    env.close()


@pytest.mark.slow
@pytest.mark.skipif(not display_available(), reason="needs a display (e.g. run under xvfb-run)")
def test_human_mode_shows_the_episode_in_a_window():
    """Where a display exists: the window shows what rgb_array draws, render() returns None, and
    PettingZoo's render_test plays "human" too."""
    import matplotlib.pyplot as plt
    from pettingzoo.test import render_test

    assert _aec_env().metadata["render_modes"] == ["human", "rgb_array", "rgb_array_list"]
    render_test(_aec_env)
    plt.close("all")
    cfg = dict(n_satellites=2, episode_orbits=0.15, render_interval_s=60.0)  # 900 s: 3 scans of 180 s
    shown = tipcue.parallel_env(**cfg, render_mode="human")
    drawn = tipcue.parallel_env(**cfg, render_mode="rgb_array")
    for env in (shown, drawn):
        env.render_options.update(width=64, height=48)
        env.reset(seed=3)
    (image,) = plt.gcf().axes[0].get_images()
    assert np.array_equal(image.get_array(), drawn.render())
    for _ in range(3):
        for env in (shown, drawn):
            env.step({a: SCAN for a in env.agents})
    assert shown.render() is None
    assert np.array_equal(plt.gcf().axes[0].get_images()[0].get_array(), drawn.render())
    shown.close()
    assert not plt.get_fignums()
    drawn.close()


# ---------------------------------------------------------------------- np_random, SuperSuit's frame_skip_v0
def test_np_random_is_seeded_at_reset_and_leaves_the_episode_alone():
    a, b, c = (tipcue.parallel_env(**SMALL) for _ in range(3))
    a.reset(seed=11)
    b.reset(seed=11)
    c.reset(seed=12)
    reference, _ = seeding.np_random(11)  # Gymnasium's own seeding convention
    draws = a.np_random.integers(0, 2**31, 8)
    assert np.array_equal(draws, b.np_random.integers(0, 2**31, 8))
    assert np.array_equal(draws, reference.integers(0, 2**31, 8))
    assert not np.array_equal(draws, c.np_random.integers(0, 2**31, 8))
    # Drawing from it changes nothing in the episode: a draws at every step, b never does.
    b.reset(seed=11)
    a.reset(seed=11)
    while a.agents:
        a.np_random.random(5)
        ra, rb = a.step({s: SCAN for s in a.agents})[1], b.step({s: SCAN for s in b.agents})[1]
        assert ra == rb
    # reset() without a seed continues the generator instead of reseeding it.
    before = a.np_random.bit_generator.state
    a.reset()
    assert a.np_random.bit_generator.state == before
    # A config seed seeds it before any reset.
    assert np.array_equal(tipcue.parallel_env(**SMALL, seed=11).np_random.integers(0, 2**31, 8), draws)


def test_supersuit_frame_skip_repeats_steps_as_np_random_draws():
    import supersuit as ss

    low, high = 1, 3
    cfg = dict(SMALL, episode_orbits=0.5)  # 3,000 s: more than the 4 x 3 scans of 180 s played
    wrapped = ss.frame_skip_v0(tipcue.parallel_env(**cfg), (low, high))
    plain = tipcue.parallel_env(**cfg)
    wrapped.reset(seed=7)
    plain.reset(seed=7)
    skips, _ = seeding.np_random(7)  # what frame_skip draws from env.unwrapped.np_random
    for _ in range(4):
        everyone_scans = {a: SCAN for a in plain.possible_agents}
        obs_w, rew_w, _, trunc_w, _ = wrapped.step(everyone_scans)
        total = dict.fromkeys(plain.possible_agents, 0.0)
        for _ in range(int(skips.integers(low, high + 1))):
            obs_p, rew_p, _, trunc_p, _ = plain.step(everyone_scans)
            for a, r in rew_p.items():
                total[a] += r
        assert rew_w == pytest.approx(total, rel=1e-12)
        assert all(np.array_equal(obs_w[a]["observation"], obs_p[a]["observation"]) for a in plain.possible_agents)
        assert trunc_w == trunc_p
    assert plain.sim.t_s > 4 * 180.0  # more than one scan per wrapped step: it did skip


# ---------------------------------------------------------------------- the observation's true bounds
def _independent_bounds(cfg: tipcue.EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """The observation bounds from physics and the config, written out here: the orbit from Kepler
    and vis-viva, the body rate from angular momentum with the inertias read from the MJCF, times
    from the episode's duration; the margins and caps are the documented definitions."""
    mu, r_e, w_e = 3.986004418e14, 6378136.6, 7.2921159e-5
    a = r_e + cfg.alt_km * 1e3
    episode_s = cfg.episode_orbits * 2 * math.pi * math.sqrt(a**3 / mu)
    margin = obs_def.ORBIT_RADIUS_MARGIN
    r_max = a * (1 + margin)
    v_ecef_max = math.sqrt(mu * (2 / (a * (1 - margin)) - 1 / a)) + w_e * r_max
    root = ET.parse(os.path.join(os.path.dirname(tipcue.__file__), "..", "models", "satellite.xml")).getroot()
    inertia = {b.get("name"): np.array(b.find("inertial").get("diaginertia").split(), float) for b in root.iter("body")}
    wheels = [inertia[f"wheel_{axis}"] for axis in "xyz"]
    js = max(wheels[0])  # about its spin axis
    total = inertia["bus"] + sum(wheels)  # each wheel: spin about its axis, transverse about the others
    rpm = 2 * math.pi / 60
    w_max, w0_max = cfg.attitude_config.wheel_max_speed_rpm * rpm, cfg.initial_wheel_speed_max_rpm * rpm
    h0 = total.max() * obs_def.INITIAL_BODY_RATE_MAX_RAD_S + math.sqrt(3) * js * w0_max
    rate = (h0 + math.sqrt(3) * js * w_max) / total.min() + w_e
    n = cfg.n_obs_targets
    t = episode_s / 1000
    lo = [-rate / math.radians(3)] * 3 + [-1] * 3 + [-r_max / r_e] * 3 + [-v_ecef_max / 7500] * 3
    hi = [rate / math.radians(3)] * 3 + [1] * 3 + [r_max / r_e] * 3 + [v_ecef_max / 7500] * 3
    reach = (r_max + r_e) / 1e6
    lo += [0] * n + [-reach] * 3 * n + [0] * n + [-t] * n + [0] * n
    hi += [1] * n + [reach] * 3 * n + [1] * n + [t] * n + [t] * n
    if cfg.observation == "plus":
        capped = min(1e4, episode_s) / 1000
        lo += [0, 0, 0, 0] + [0] * n
        hi += [obs_def.PLUS_COUNT_CAP, capped, capped, episode_s / 1e4] + [10] * n
    return np.array(lo), np.array(hi)


@pytest.mark.parametrize("variant", ["paper", "plus"])
def test_every_observation_lies_in_bounds_derived_from_physics(variant):
    cfg = tipcue.EnvConfig(n_satellites=3, episode_orbits=0.4, target_rate_per_hour=5000.0, n_obs_targets=8,
                           observation=variant, observe_all=True)
    low, high = _independent_bounds(cfg)
    env = tipcue.parallel_env(cfg)
    box = env.observation_space("sat_0")["observation"]
    assert np.all(np.isfinite(box.low)) and np.all(np.isfinite(box.high))
    np.testing.assert_allclose(box.low, low, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(box.high, high, rtol=1e-6, atol=1e-7)
    policy = make_policy("greedy", 8)
    seen_lo, seen_hi, n_obs = np.full(low.shape, np.inf), np.full(low.shape, -np.inf), 0
    for seed in (0, 1):
        obs, infos = env.reset(seed=seed)
        while True:
            rows = np.stack([obs[a]["observation"] for a in env.possible_agents]).astype(float)
            assert np.all((rows >= low.astype(np.float32)) & (rows <= high.astype(np.float32))), "outside the bounds"
            seen_lo, seen_hi, n_obs = np.minimum(seen_lo, rows.min(0)), np.maximum(seen_hi, rows.max(0)), n_obs + 3
            if not env.agents:
                break
            need = [a for a in env.agents if infos[a]["needs_action"]]
            acts = policy(np.stack([obs[a]["observation"] for a in need]),
                          {"action_mask": np.stack([obs[a]["action_mask"] for a in need])})
            obs, _, _, _, infos = env.step(dict(zip(need, map(int, acts))))
    # The episodes exercised the features: full target lists, open windows, a turning body.
    lay = env.sim.layout
    assert n_obs > 200 and (seen_hi[lay.priority] > 0).sum() >= 4 and seen_lo[lay.window_open].min() < 0
    assert np.abs(np.r_[seen_lo[lay.omega], seen_hi[lay.omega]]).max() > 0.05


def test_supersuit_normalize_obs_runs_on_the_bounded_box():
    import supersuit as ss

    env = ss.normalize_obs_v0(ObservationOnlyParallelEnv(tipcue.parallel_env(**SMALL)), env_min=-1.0, env_max=1.0)
    raw = tipcue.parallel_env(**SMALL)
    box = raw.observation_space("sat_0")["observation"]
    obs, _ = env.reset(seed=2)
    raw_obs, _ = raw.reset(seed=2)
    for _ in range(6):  # 180 s scans in a 1,500 s episode
        for a in raw.possible_agents:
            x = raw_obs[a]["observation"]
            assert np.all(np.abs(obs[a]) <= 1.0)
            np.testing.assert_allclose(obs[a], (x - box.low) / (box.high - box.low) * 2 - 1, rtol=1e-5, atol=1e-6)
        obs, *_ = env.step({a: SCAN for a in raw.possible_agents})
        raw_obs, *_ = raw.step({a: SCAN for a in raw.possible_agents})
    gym_env = ss.normalize_obs_v0(tipcue.make_gym_env(**SMALL))
    first, _ = gym_env.reset(seed=0)
    assert first.dtype == np.float32 and np.all((first >= 0) & (first <= 1))


def test_gymnasium_check_env_has_no_warning():
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning fails, bounds and render modes included
        env = gymnasium.make(tipcue.GYM_ENV_ID, **SMALL)
        env.unwrapped.parallel.render_options.update(width=64, height=48)
        check_env(env.unwrapped)  # with a spec: it also makes the env in every listed render mode
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(tipcue.make_gym_env(**SMALL), skip_render_check=True)
    assert [str(w.message) for w in caught] == []
