"""Cost of the policy + value MLPs: PPO training per sample per epoch, and inference per decision.

Prints one JSON line per case. Defaults match the paper's real env: D = 12 + 7 * 32 = 236
observations, A = 33 actions, torch with 2 threads (this machine has 2 cores).

* ``train``: one PPO minibatch step (policy + value forward, clipped loss, backward, Adam step)
  on a minibatch of ``--batch`` decisions (4096 by default; also the RLlib default 128), reported
  as milliseconds per sample per epoch: a batch of B decisions trained for E epochs costs about
  ``B * E * ms_per_sample_epoch`` ms.
* ``infer``: the collection policy (:class:`tipcue.rl.models.DecidingActor`) choosing actions for
  1, 6 or 36 satellites deciding in the same step (one batched forward), milliseconds per call and
  per decision, against the paper's 10-20 ms per decision.

    python bench/rl_mlp_cost.py            # ~1 minute
    python bench/rl_mlp_cost.py --hidden 2048,2048 512,512 256,256 --threads 1 2
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import torch  # noqa: E402
from tensordict import TensorDict  # noqa: E402

from tipcue.rl.models import ActorCritic, DecidingActor  # noqa: E402


def timeit(fn, reps: int, warmup: int = 2) -> tuple[float, float]:
    """(min, median) seconds per call. This VM's CPU capacity varies up to 2x over seconds
    (host contention), so the minimum is the cost and the median shows the noise."""
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), statistics.median(ts)


def bench_train(hidden, batch, threads, D, A, reps):
    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)  # as PPOTrainer does
    torch.manual_seed(0)
    model = ActorCritic(D, A, hidden)
    opt = torch.optim.Adam(model.parameters(), lr=3e-5, eps=1e-5)
    obs = torch.randn(batch, D)
    mask = torch.rand(batch, A) < 0.7
    mask[:, -1] = True
    with torch.no_grad():
        act = model.dist(obs, mask).sample()
        old_lp = model.dist(obs, mask).log_prob(act)
    adv, tgt = torch.randn(batch), torch.randn(batch)

    def step():
        d = model.dist(obs, mask)
        ratio = (d.log_prob(act) - old_lp).exp()
        pg = -torch.min(ratio * adv, ratio.clamp(0.7, 1.3) * adv).mean()
        v = 0.5 * (model.value(obs) - tgt).pow(2).mean()
        loss = pg + v - 0.0 * d.entropy().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    t, med = timeit(step, reps)
    n_params = sum(p.numel() for p in model.parameters())
    return dict(case="train", hidden=list(hidden), batch=batch, threads=threads, params=n_params,
                ms_per_step=round(1e3 * t, 3), ms_per_sample_epoch=round(1e3 * t / batch, 5),
                median_ms_per_sample_epoch=round(1e3 * med / batch, 5))


def bench_infer(hidden, n_deciding, n_sats, threads, D, A, reps):
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    model = ActorCritic(D, A, hidden)
    actor = DecidingActor(model.policy)
    S = max(n_sats, n_deciding)
    deciding = torch.zeros(S, dtype=torch.bool)
    deciding[:n_deciding] = True
    td = TensorDict(
        {"agents": TensorDict(
            {"observation": torch.randn(S, D), "action_mask": torch.ones(S, A, dtype=torch.bool),
             "mask": deciding}, batch_size=(S,))},
        batch_size=(),
    )
    with torch.no_grad():
        t, med = timeit(lambda: actor(td), reps, warmup=10)
    return dict(case="infer", hidden=list(hidden), deciding=n_deciding, satellites=S, threads=threads,
                ms_per_call=round(1e3 * t, 4), ms_per_decision=round(1e3 * t / n_deciding, 4),
                median_ms_per_call=round(1e3 * med, 4))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--hidden", nargs="+", default=["2048,2048", "256,256"])
    p.add_argument("--batch", nargs="+", type=int, default=[4096, 128])
    p.add_argument("--threads", nargs="+", type=int, default=[2])
    p.add_argument("--deciding", nargs="+", type=int, default=[1, 6, 36])
    p.add_argument("--obs-dim", type=int, default=12 + 7 * 32)
    p.add_argument("--actions", type=int, default=33)
    p.add_argument("--reps", type=int, default=8)
    a = p.parse_args()
    hiddens = [tuple(int(x) for x in h.split(",")) for h in a.hidden]
    for th in a.threads:
        for h in hiddens:
            for b in a.batch:
                reps = a.reps if b >= 1024 else 20 * a.reps
                print(json.dumps(bench_train(h, b, th, a.obs_dim, a.actions, reps)), flush=True)
            for n in a.deciding:
                print(json.dumps(bench_infer(h, n, n, th, a.obs_dim, a.actions, 40 * a.reps)), flush=True)


if __name__ == "__main__":
    main()
