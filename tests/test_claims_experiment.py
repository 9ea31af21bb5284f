"""bench/claims_experiment.py's claims block against a brute-force reading of the episode's event log."""

from __future__ import annotations

import numpy as np

import tipcue

from scripts import load_script


def _module():
    return load_script("bench/claims_experiment.py")


def _brute_force(sim, sat: int, targets: np.ndarray) -> np.ndarray:
    """Slot n claimed: some other satellite's last decision at or before the last broadcast imaged targets[n]."""
    t_b = (sim.k // sim.comm_period_k) * sim.comm_period_k * sim.control_period_s
    last = {}
    for t, s, action, target in sim.log.decisions:
        if t <= t_b:
            last[s] = target if action != sim.n_obs else -1
    claims = {target for s, target in last.items() if s != sat and target >= 0}
    return np.array([t in claims for t in targets.tolist()])


def test_claims_follow_the_event_log_and_greedy_skips_them():
    mod = _module()
    checks = []

    class Checked(mod.ClaimsObservation):
        """The block as the env gets it, and the brute force at the same instant."""

        def features(self, sim, sats, rows, counts):
            out = super().features(sim, sats, rows, counts)
            valid = rows >= 0
            targets = np.where(valid, sim.windows.target[np.where(valid, rows, 0)], -1)
            expect = np.stack([_brute_force(sim, int(s), t) & v for s, t, v in zip(sats, targets, valid)])
            checks.append((out > 0.5, expect))
            return out

    cfg = tipcue.EnvConfig(constellation="string", n_satellites=4, target_rate_per_hour=1000.0, episode_orbits=0.5,
                           observation=Checked)
    env = tipcue.parallel_env(cfg)
    policy = mod.GreedyClaimsPolicy(cfg.n_obs_targets)
    n = cfg.n_obs_targets
    obs, infos = env.reset(seed=5)
    picks = 0
    while env.agents:
        actions = {}
        for a in [a for a in env.agents if infos[a]["needs_action"]]:
            o, mask = obs[a]["observation"], obs[a]["action_mask"].astype(bool)
            claimed = o[12 + 7 * n :] > 0.5
            act = int(policy(o[None], {"action_mask": mask[None]})[0])
            assert act == n or (mask[act] and not claimed[act])  # never a claimed or masked target
            actions[a] = act
            picks += 1
        obs, _, _, _, infos = env.step(actions)
    env.close()
    assert picks > 50 and checks
    for got, expect in checks:
        np.testing.assert_array_equal(got, expect)
    assert sum(int(got.sum()) for got, _ in checks) > 0  # some slot was claimed


def test_claims_without_comm_are_empty_and_other_comm_is_refused():
    mod = _module()
    for comm, ok in (("none", True), ("los", False)):
        cfg = tipcue.EnvConfig(constellation="string", n_satellites=3, episode_orbits=0.1, comm=comm,
                               observation=mod.ClaimsObservation)
        env = tipcue.parallel_env(cfg)
        if ok:
            obs, _ = env.reset(seed=1)
            policy = mod.GreedyClaimsPolicy(cfg.n_obs_targets)
            while env.agents:
                assert all(not (obs[a]["observation"][12 + 7 * 32 :]).any() for a in env.agents)
                acts = {a: int(policy(obs[a]["observation"][None], {"action_mask": obs[a]["action_mask"][None]})[0])
                        for a in env.agents}
                obs, *_ = env.step(acts)
        else:
            try:
                env.reset(seed=1)
                raise AssertionError("comm 'los' was not refused")
            except ValueError as exc:
                assert "ClaimsObservation models comm 'free'" in str(exc)
        env.close()
