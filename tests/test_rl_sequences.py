"""Decision sequences (tipcue.rl.sequences) against the ground truth logged by the toy env."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector

from tipcue.rl.adapter import AsyncMultiAgentEnv
from tipcue.rl.models import ActorCritic, DecidingActor
from tipcue.rl.sequences import DecisionSequencer
from tipcue.rl.toy import ToyAsyncEnv, ToyConfig


def make_collector(seed, frames_per_batch, n_batches, **toy):
    cfg = ToyConfig(seed=seed, log=True, **toy)
    env = AsyncMultiAgentEnv(ToyAsyncEnv(cfg))
    torch.manual_seed(seed)
    model = ActorCritic(cfg.obs_dim, cfg.n_actions, (16,))
    col = Collector(
        env,
        DecidingActor(model.policy),
        frames_per_batch=frames_per_batch,
        total_frames=frames_per_batch * n_batches,
        auto_register_policy_transforms=False,
    )
    return col, env.base_env


def collect_decisions(tables, S):
    """Per (worker, agent) list of decision rows, in order, across batches."""
    out: dict[tuple[int, int], list[dict]] = {}
    for tab in tables:
        v = tab[tab["valid"]]
        for i in range(v.shape[0]):
            key = (int(v["worker"][i]), int(v["agent"][i]))
            out.setdefault(key, []).append({k: v[k][i] for k in v.keys()})
    return out


def check_against_log(decisions, log, agent):
    gt = [d for d in log if d["agent"] == agent]
    assert len(decisions) >= 1
    # the env logs a decision when it closes; decisions still open at the end are carried
    assert len(decisions) == len(gt)
    for d, g in zip(decisions, gt):
        assert d["t_start"].item() == pytest.approx(g["t_start"], abs=1e-9)
        assert d["t_end"].item() == pytest.approx(g["t_end"], abs=1e-9)
        assert d["dt"].item() == pytest.approx(g["t_end"] - g["t_start"], abs=1e-9)
        assert d["reward"].item() == pytest.approx(g["reward"], abs=1e-12)
        assert int(d["action"]) == g["action"]
        assert bool(d["terminated"]) == g["terminated"]
        assert bool(d["truncated"]) == g["truncated"]
        assert bool(d["episode_done"]) == (g["terminated"] or g["truncated"])
        # it was chosen from a legal mask (the toy's last action is always legal)
        assert bool(d["action_mask"][-1])


@pytest.mark.parametrize("frames_per_batch", [pytest.param(1, marks=pytest.mark.slow),
                                              pytest.param(7, marks=pytest.mark.slow), 64])
def test_sequences_match_toy_ground_truth(frames_per_batch):
    # ~900 decisions, ~100 terminated or truncated episodes and ~450 mid-action rewards at 700 steps
    n_steps = 700 if frames_per_batch > 1 else 500
    col, toy = make_collector(
        seed=frames_per_batch, frames_per_batch=frames_per_batch,
        n_batches=n_steps // frames_per_batch, episode_time=15.0, terminate_prob=0.5,
    )
    seq = DecisionSequencer()
    tables, carried = [], 0
    for batch in col:
        tables.append(seq(batch))
        carried += seq.stats.completed_carried
        assert seq.stats.orphans == 0
    col.shutdown()
    S = toy.config.n_agents
    got = collect_decisions(tables, S)
    for a in range(S):
        check_against_log(got[(0, a)], toy.decision_log, a)
    log = toy.decision_log
    # the scenario exercises what it claims to
    assert carried > 0  # decisions whose outcome fell in a later batch
    assert any(d["terminated"] for d in log) and any(d["truncated"] for d in log)
    # rewards paid to an agent strictly inside one of its decisions (it was not deciding)
    mid_action = [
        (ep, a, t) for (ep, a, t, r) in toy.reward_log
        if any(d["episode"] == ep and d["agent"] == a and d["t_start"] < t < d["t_end"] for d in log)
    ]
    assert len(mid_action) > 10
    # and GAE chain ends: every episode end and every lane's last decision of a batch
    for tab in tables:
        v = tab["valid"]
        assert (tab["done"][v] >= tab["episode_done"][v]).all()


def test_rewards_to_non_deciding_agents_are_kept():
    """A relay paid to an agent in the middle of its action lands in that decision's R."""
    col, toy = make_collector(seed=3, frames_per_batch=5, n_batches=100, relay=0.5, terminate_prob=0.0)
    seq = DecisionSequencer()
    total = 0.0
    for batch in col:
        tab = seq(batch)
        total += float(tab["reward"][tab["valid"]].sum())
        pending = float(seq.carry["reward"][seq.carry["valid"]].sum())
    col.shutdown()
    paid = sum(r for (_, _, _, r) in toy.reward_log)
    # every unit of reward paid is either in a completed decision or in a carried one
    assert total + pending == pytest.approx(paid, abs=1e-9)
    # and a sizeable part of it went to agents in the middle of their actions
    log = toy.decision_log
    relay_mid = sum(
        r for (ep, a, t, r) in toy.reward_log
        if any(d["episode"] == ep and d["agent"] == a and d["t_start"] < t < d["t_end"] for d in log)
    )
    assert relay_mid > 0.05 * paid


@pytest.mark.slow
def test_two_envs_stacked_map_to_lanes():
    """[W, T] batches: lane l is agent l % S of env l // S."""
    cols = [make_collector(seed=s, frames_per_batch=11, n_batches=40, episode_time=10.0) for s in (10, 11)]
    seq = DecisionSequencer()
    tables = []
    for pair in zip(*(c for c, _ in cols)):
        tables.append(seq(torch.stack(list(pair))))
    for c, _ in cols:
        c.shutdown()
    S = cols[0][1].config.n_agents
    got = collect_decisions(tables, S)
    for w, (_, toy) in enumerate(cols):
        for a in range(S):
            check_against_log(got[(w, a)], toy.decision_log, a)


@pytest.mark.slow
def test_carry_survives_state_dict_roundtrip():
    col, toy = make_collector(seed=4, frames_per_batch=9, n_batches=80)
    a, b = DecisionSequencer(), None
    ref_tables, new_tables = [], []
    for i, batch in enumerate(col):
        ref_tables.append(a(batch))
        if i == 40:
            b = DecisionSequencer()
            b.load_state_dict(a.state_dict())
        elif b is not None:
            new_tables.append(b(batch))
    col.shutdown()
    for x, y in zip(ref_tables[41:], new_tables):
        assert (x == y).all()


def _toy_batch(deciding, next_deciding, reward, done=None):
    """A hand-made [T] batch for one env with S agents."""
    deciding = torch.tensor(deciding, dtype=torch.bool)
    next_deciding = torch.tensor(next_deciding, dtype=torch.bool)
    T, S = deciding.shape
    done = torch.zeros(T, 1, dtype=torch.bool) if done is None else torch.tensor(done).reshape(T, 1)
    t = torch.arange(T, dtype=torch.float64)
    td = TensorDict(
        {
            "agents": TensorDict(
                {
                    "observation": torch.randn(T, S, 2),
                    "action_mask": torch.ones(T, S, 3, dtype=torch.bool),
                    "mask": deciding,
                    "action": torch.zeros(T, S, dtype=torch.int64),
                    "action_log_prob": torch.zeros(T, S),
                    "t": t[:, None, None].expand(T, S, 1).clone(),
                    "dt": torch.ones(T, S, 1, dtype=torch.float64),
                },
                batch_size=(T, S),
            ),
            "next": TensorDict(
                {
                    "agents": TensorDict(
                        {
                            "observation": torch.randn(T, S, 2),
                            "mask": next_deciding,
                            "reward": torch.tensor(reward, dtype=torch.float64)[..., None],
                            "t": (t + 1)[:, None, None].expand(T, S, 1).clone(),
                            "dt": torch.ones(T, S, 1, dtype=torch.float64),
                        },
                        batch_size=(T, S),
                    ),
                    "done": done,
                    "terminated": done.clone(),
                    "truncated": torch.zeros_like(done),
                },
                batch_size=(T,),
            ),
        },
        batch_size=(T,),
    )
    return td


def test_hand_made_batch_and_contract_violation():
    # agent 0 decides at 0 and 2 (ends at steps 1 and 3); agent 1 decides at 0, pending at the end
    b = _toy_batch(
        deciding=[[1, 1], [0, 0], [1, 0], [0, 0]],
        next_deciding=[[0, 0], [1, 0], [0, 0], [1, 0]],
        reward=[[0.0, 0.5], [1.0, 0.0], [0.25, 0.0], [2.0, 0.125]],
    )
    seq = DecisionSequencer()
    tab = seq(b)
    assert tab.shape == (2, 2)
    assert tab["valid"].tolist() == [[True, True], [False, False]]
    assert tab["reward"][0].tolist() == [1.0, 2.25]
    assert tab["done"][0].tolist() == [False, True]  # last completed in the batch ends the chain
    assert seq.stats.pending == 1 and float(seq.carry["reward"][1]) == 0.625
    # agent 0's decision ended at step 0 but it is not asked to decide at step 1
    bad = _toy_batch(
        deciding=[[1, 1], [0, 0]], next_deciding=[[1, 0], [0, 0]], reward=[[0, 0], [0, 0]]
    )
    with pytest.raises(ValueError, match="not asked to decide"):
        DecisionSequencer()(bad)
    # a carried decision whose agent decides at step 0 of the next batch: envs were reset
    again = _toy_batch(deciding=[[1, 1]], next_deciding=[[1, 1]], reward=[[0, 0]])
    with pytest.raises(ValueError, match="flush"):
        seq(again)
    assert seq.flush() == 1
    seq(again)


def test_reward_sharing_mixes_each_agent_with_the_mean_and_keeps_the_team_total():
    from tipcue.rl.ppo import share_rewards

    gen = torch.Generator().manual_seed(0)
    W, T, S = 2, 5, 4
    r = torch.rand(W, T, S, 1, generator=gen, dtype=torch.float64) * (torch.rand(W, T, S, 1, generator=gen) < 0.3)
    batch = TensorDict({"next": TensorDict({"agents": TensorDict({"reward": r.clone()}, batch_size=(W, T, S))},
                                           batch_size=(W, T))}, batch_size=(W, T))
    for x in (0.0, 0.25, 1.0):
        got = share_rewards(batch, x)["next", "agents", "reward"]
        for w in range(W):
            for t in range(T):
                mean = sum(float(r[w, t, j, 0]) for j in range(S)) / S
                for i in range(S):
                    assert float(got[w, t, i, 0]) == pytest.approx((1 - x) * float(r[w, t, i, 0]) + x * mean, abs=1e-15)
        torch.testing.assert_close(got.sum(-2), r.sum(-2), rtol=0, atol=1e-12)
    assert torch.equal(batch["next", "agents", "reward"], r)  # the collected batch is left as it is
