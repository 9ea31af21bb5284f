"""Targets: the Poisson appearance process, uniform locations and priorities, validation."""

import math

import numpy as np
import pytest
from scipy import stats

from tipcue import mission
from tipcue.orbit import R_EARTH_M


def test_count_is_poisson_over_many_seeds():
    rate, duration = 200.0, 1800.0  # mean 100 targets
    seeds = np.random.SeedSequence(20261213).spawn(2000)
    counts = np.array([mission.sample_targets(np.random.default_rng(s), rate, duration).n_targets for s in seeds])
    mean = rate * duration / 3600.0
    # Standard errors: mean sqrt(100 / 2000) = 0.22; variance about sqrt(2 * 100^2 / 2000) = 3.2.
    assert abs(counts.mean() - mean) < 1.0
    assert abs(counts.var(ddof=1) - mean) < 15.0
    # The whole distribution, against the Poisson pmf (chi-square over well-filled bins).
    values = np.arange(70, 131)
    observed = np.array([(counts == v).sum() for v in values])
    observed = np.concatenate([[np.sum(counts < 70)], observed, [np.sum(counts > 130)]])
    pmf = stats.poisson.pmf(values, mean)
    expected = np.concatenate([[stats.poisson.cdf(69, mean)], pmf, [stats.poisson.sf(130, mean)]]) * counts.size
    chi2 = np.sum((observed - expected) ** 2 / expected)
    assert stats.chi2.sf(chi2, df=observed.size - 1) > 1e-3


def test_times_locations_and_priorities_are_uniform():
    targets = mission.sample_targets(np.random.default_rng(7), 5000.0, 7200.0)  # about 10,000 targets
    n = targets.n_targets
    assert 9500 < n < 10500
    t = targets.appear_time_s
    assert np.all(np.diff(t) >= 0.0) and t[0] >= 0.0 and t[-1] < 7200.0
    assert stats.kstest(t, "uniform", args=(0.0, 7200.0)).pvalue > 1e-3
    u = targets.u_ecef
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(targets.r_ecef_m, R_EARTH_M * u, rtol=1e-15)
    # Uniform on the sphere: z uniform on [-1, 1] (Archimedes), longitude uniform, mean vector ~ 0.
    assert stats.kstest(u[:, 2], "uniform", args=(-1.0, 2.0)).pvalue > 1e-3
    assert stats.kstest(np.arctan2(u[:, 1], u[:, 0]), "uniform", args=(-math.pi, 2 * math.pi)).pvalue > 1e-3
    assert np.all(np.abs(u.mean(axis=0)) < 5.0 / math.sqrt(3.0 * n))  # each component has variance 1/3
    assert stats.kstest(targets.priority, "uniform", args=(0.0, 1.0)).pvalue > 1e-3
    assert targets.priority.min() >= 0.0 and targets.priority.max() <= 1.0


def test_the_sphere_test_can_fail():
    # Points uniform in latitude (a common mistake) crowd the poles: the same test rejects them.
    lat = np.random.default_rng(3).uniform(-math.pi / 2, math.pi / 2, 10000)
    assert stats.kstest(np.sin(lat), "uniform", args=(-1.0, 2.0)).pvalue < 1e-6


def test_deterministic_given_the_generator():
    a = mission.sample_targets(np.random.default_rng(42), 1000.0, 3600.0)
    b = mission.sample_targets(np.random.default_rng(42), 1000.0, 3600.0)
    c = mission.sample_targets(np.random.default_rng(43), 1000.0, 3600.0)
    for name in ("r_ecef_m", "u_ecef", "priority", "appear_time_s"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.n_targets != c.n_targets or not np.array_equal(a.appear_time_s, c.appear_time_s)


def test_arrays_are_read_only_and_prefix_by_appearance():
    targets = mission.sample_targets(np.random.default_rng(1), 1000.0, 3600.0)
    with pytest.raises(ValueError):
        targets.priority[0] = 0.5
    t = targets.appear_time_s
    assert targets.n_appeared_by(t[10]) == 11
    assert targets.n_appeared_by(-1.0) == 0
    assert targets.n_appeared_by(1e9) == targets.n_targets
    np.testing.assert_array_equal(targets.n_appeared_by(t[[3, 5]]), [4, 6])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(rate_per_hour=0.0), "rate_per_hour"),
        (dict(rate_per_hour=-5.0), "rate_per_hour"),
        (dict(rate_per_hour=float("nan")), "rate_per_hour"),
        (dict(rate_per_hour=float("inf")), "rate_per_hour"),
        (dict(rate_per_hour="100"), "rate_per_hour"),
        (dict(rate_per_hour=True), "rate_per_hour"),
        (dict(duration_s=0.0), "duration_s"),
        (dict(duration_s=-1.0), "duration_s"),
        (dict(duration_s=float("nan")), "duration_s"),
        (dict(rate_per_hour=1e9, duration_s=1e5), "expected number of targets"),
    ],
)
def test_bad_inputs_raise(kwargs, match):
    args = dict(rng=np.random.default_rng(0), rate_per_hour=100.0, duration_s=3600.0) | kwargs
    with pytest.raises(ValueError, match=match):
        mission.sample_targets(**args)


def test_rng_must_be_a_generator():
    for bad in (0, np.random.RandomState(0), None):
        with pytest.raises(ValueError, match="numpy.random.Generator"):
            mission.sample_targets(bad, 100.0, 3600.0)


def test_targets_validate_their_arrays():
    u = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    ok = mission.Targets.from_unit_vectors(2 * u, [0.1, 0.9], [0.0, 5.0])
    np.testing.assert_allclose(ok.u_ecef, u)
    with pytest.raises(ValueError, match="sorted"):
        mission.Targets.from_unit_vectors(u, [0.1, 0.9], [5.0, 0.0])
    with pytest.raises(ValueError, match="priority"):
        mission.Targets.from_unit_vectors(u, [0.1, 1.5], [0.0, 5.0])
    with pytest.raises(ValueError, match="shape"):
        mission.Targets.from_unit_vectors(u, [0.1], [0.0, 5.0])
    with pytest.raises(ValueError, match="unit"):
        mission.Targets(r_ecef_m=R_EARTH_M * u, u_ecef=2 * u, priority=[0.1, 0.2], appear_time_s=[0.0, 1.0])
