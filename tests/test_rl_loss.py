"""The PPO objective (tipcue.rl.loss.ppo_loss) on a hand-computed two-decision minibatch.

Decision 0: new probability 0.5, old 0.25 (ratio 2), advantage +1; decision 1: new 0.2, old 0.4
(ratio 0.5), advantage -2; values (1, 3) against targets (2, 0); entropies (0.7, 0.3); eps 0.2.
By hand:
* clipped policy terms: -min(2 * 1, 1.2 * 1) = -1.2 and -min(0.5 * -2, 0.8 * -2) = +1.6: mean 0.2
  (the clip binds on both: it caps the gain of the first and keeps the full loss of the second);
* value: 0.5 * mean((1 - 2)^2, (3 - 0)^2) = 2.5; capped at 4: 0.5 * mean(1, 4) = 1.25;
* entropy 0.5; KL k3 estimator: mean((2 - 1) - ln 2, (0.5 - 1) + ln 2) = 0.25; clip fraction 1;
* total at vf 0.5, entropy 0.01, KL 0.1: 0.2 + 1.25 - 0.005 + 0.025 = 1.47;
* with standardised advantages (1, -2) -> (+1/sqrt 2, -1/sqrt 2):
  (-1.2 + 0.8) / 2 / sqrt 2 = -0.1 sqrt 2.
"""

from __future__ import annotations

import math

import pytest
import torch

from tipcue.rl.loss import ppo_loss

LOGP = torch.log(torch.tensor([0.5, 0.2], dtype=torch.float64))
OLD = torch.log(torch.tensor([0.25, 0.4], dtype=torch.float64))
ADV = torch.tensor([1.0, -2.0], dtype=torch.float64)
VALUE = torch.tensor([1.0, 3.0], dtype=torch.float64)
TARGET = torch.tensor([2.0, 0.0], dtype=torch.float64)
ENT = torch.tensor([0.7, 0.3], dtype=torch.float64)


def test_hand_computed_terms_and_total():
    t = ppo_loss(LOGP, OLD, ADV, VALUE, TARGET, ENT, clip_eps=0.2, vf_coef=0.5, ent_coef=0.01, kl_coef=0.1,
                 normalize_advantage=False)  # fmt: skip
    assert float(t.policy) == pytest.approx(0.2, abs=1e-12)
    assert float(t.value) == pytest.approx(2.5, abs=1e-12)
    assert float(t.entropy) == pytest.approx(0.5, abs=1e-12)
    assert float(t.approx_kl) == pytest.approx(0.25, abs=1e-12)
    assert float(t.clip_frac) == 1.0
    assert float(t.total) == pytest.approx(0.2 + 0.5 * 2.5 - 0.01 * 0.5 + 0.1 * 0.25, abs=1e-12)


def test_value_cap_and_normalised_advantages():
    t = ppo_loss(LOGP, OLD, ADV, VALUE, TARGET, ENT, clip_eps=0.2, vf_coef=0.5, vf_loss_clip=4.0)
    assert float(t.value) == pytest.approx(1.25, abs=1e-12)
    assert float(t.policy) == pytest.approx(-0.1 * math.sqrt(2.0), rel=1e-7)
    assert float(t.total) == pytest.approx(-0.1 * math.sqrt(2.0) + 0.5 * 1.25, rel=1e-7)  # no entropy, no KL


def test_gradient_raises_an_advantaged_action_inside_the_clip_range_only():
    """d L_clip / d log_prob: -A rho inside [1 - eps, 1 + eps] (or where the clip does not bind), 0 where it binds."""
    logp = torch.log(torch.tensor([0.26, 0.5, 0.2], dtype=torch.float64)).requires_grad_(True)
    old = torch.log(torch.tensor([0.25, 0.25, 0.4], dtype=torch.float64))
    adv = torch.tensor([1.0, 1.0, 1.0], dtype=torch.float64)
    t = ppo_loss(logp, old, adv, VALUE[:1].expand(3), TARGET[:1].expand(3), ENT[:1].expand(3), clip_eps=0.2,
                 vf_coef=0.0, normalize_advantage=False)  # fmt: skip
    t.total.backward()
    ratio = 0.26 / 0.25
    # inside the range: -A rho / 3; ratio 2 > 1.2 with A > 0: clipped, no gradient; ratio 0.5 < 0.8 with
    # A > 0: min picks the unclipped term, gradient -A rho / 3.
    assert logp.grad.tolist() == pytest.approx([-ratio / 3, 0.0, -0.5 / 3], abs=1e-12)
