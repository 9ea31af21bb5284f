"""The shared scalar checks: what they accept, and errors that say what is allowed."""

import math

import numpy as np
import pytest

from tipcue.checks import check_int, check_real


def test_check_real_accepts_finite_numbers_in_range_and_returns_floats():
    assert check_real(3, "x", 0.0, 10.0) == 3.0 and type(check_real(3, "x", 0.0, 10.0)) is float
    assert check_real(np.float32(0.5), "x", 0.0, 1.0) == 0.5
    assert check_real(0.0, "x", 0.0, 1.0) == 0.0  # closed below by default
    assert check_real(-1e300, "x") == -1e300  # unbounded by default


@pytest.mark.parametrize(
    "value, kwargs, match",
    [
        (True, {}, r"x must be a finite number, got True"),
        ("1", {}, r"x must be a finite number, got '1'"),
        (math.nan, dict(low=0.0, high=2.0, unit="km"), r"x must be a finite number in \[0.0, 2.0\] km, got nan"),
        (math.inf, dict(low=0.0, low_open=True), r"x must be a finite number in \(0.0, inf\), got inf"),
        (0.0, dict(low=0.0, high=1.0, low_open=True), r"x must be in \(0.0, 1.0\], got 0.0"),
        (1.5, dict(low=0.0, high=1.0, unit="s"), r"x must be in \[0.0, 1.0\] s, got 1.5"),
    ],
)
def test_check_real_errors(value, kwargs, match):
    with pytest.raises(ValueError, match=match):
        check_real(value, "x", **kwargs)


def test_check_int():
    assert check_int(np.int64(4), "n", 1) == 4 and type(check_int(np.int64(4), "n", 1)) is int
    with pytest.raises(ValueError, match=r"n must be an int >= 1, got 2.0 \(float\)"):
        check_int(2.0, "n", 1)
    with pytest.raises(ValueError, match=r"n must be an int in \[1, 3\], got True \(bool\)"):
        check_int(True, "n", 1, 3)
    with pytest.raises(ValueError, match=r"n must be an int in \[1, 3\], got 4"):
        check_int(4, "n", 1, 3)
