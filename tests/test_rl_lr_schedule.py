"""The learning-rate schedule (``PPOConfig.lr_final``): a straight line in the env steps collected,
checked against the rate each update of a short run logged and the optimizer holds."""

from __future__ import annotations

import numpy as np
import pytest

from tipcue.rl.config import make_config
from tipcue.rl.learner import learning_rate
from tipcue.rl.plotting import read_scalar
from tipcue.rl.ppo import PPOTrainer


def test_learning_rate_is_a_line_from_lr_to_lr_final():
    cfg = make_config("toy", lr=1e-3, lr_final=1e-4, total_frames=1000)
    assert learning_rate(cfg, 0) == pytest.approx(1e-3, rel=1e-12)
    assert learning_rate(cfg, 250) == pytest.approx(1e-3 - 0.25 * 9e-4, rel=1e-12)
    assert learning_rate(cfg, 1000) == pytest.approx(1e-4, rel=1e-12)
    assert learning_rate(cfg, 3000) == pytest.approx(1e-4, rel=1e-12)  # continued past the end
    up = make_config("toy", lr=1e-4, lr_final=1e-3, total_frames=1000)  # a ramp up is a line too
    assert learning_rate(up, 500) == pytest.approx(5.5e-4, rel=1e-12)
    constant = make_config("toy", lr=3e-4, total_frames=1000)
    assert {learning_rate(constant, f) for f in (0, 10, 1000, 5000)} == {3e-4}
    with pytest.raises(ValueError, match="frames"):
        learning_rate(cfg, -1)


@pytest.mark.parametrize("bad", [0.0, -1e-4, float("nan")])
def test_lr_final_out_of_range_is_refused(bad):
    with pytest.raises(ValueError, match="lr_final"):
        make_config("toy", lr_final=bad)


@pytest.mark.slow
def test_each_update_uses_the_scheduled_rate(tmp_path):
    lr, lr_final, batch, total = 2e-3, 2e-4, 256, 1024
    cfg = make_config(
        "toy", workers=0, total_frames=total, frames_per_batch=batch, lr=lr, lr_final=lr_final,
        run_dir=str(tmp_path), progress=False, loggers="csv", checkpoint_every=0, seed=0, threads=1,
    )
    trainer = PPOTrainer(cfg)
    trainer.run()
    steps, logged = read_scalar(tmp_path, "ppo/lr")
    # update k (1-based) trains on the batch that brought the run to k * batch env steps
    frames = batch * np.arange(1, total // batch + 1)
    expected = lr + (lr_final - lr) * frames / total
    np.testing.assert_allclose(logged, expected, rtol=1e-6)
    assert trainer.optimizer.param_groups[0]["lr"] == pytest.approx(lr_final, rel=1e-12)
