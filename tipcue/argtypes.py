"""argparse value types shared by the command lines (``tipcue``'s subcommands, benchmark options)."""

from __future__ import annotations

import argparse


def positive_int(text: str) -> int:
    """An integer >= 1, or an argparse error that says what was given."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def positive_float(text: str) -> float:
    """A number > 0, or an argparse error that says what was given."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {value}")
    return value


def key_value(text: str):
    """``KEY=VALUE`` -> ``(key, value)``: the value read as a Python literal (``0.4``, ``None``,
    ``True``, ``(1, 2)``, ``inf`` as ``float('inf')``...), else kept as a string."""
    import ast
    import math

    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE with a non-empty KEY, got {text!r}")
    raw = raw.strip()
    if raw in ("inf", "+inf", "math.inf"):
        return key, math.inf
    try:
        value = ast.literal_eval(raw)
    except (ValueError, SyntaxError):
        value = raw
    return key, value


def add_env_arguments(parser: argparse.ArgumentParser) -> None:
    """The env settings every command that builds environments takes: ``--attitude-profile`` and
    ``--env-option KEY=VALUE`` (any :class:`tipcue.EnvConfig` field, repeatable)."""
    from tipcue.attitude.profiles import ATTITUDE_PROFILES, DEFAULT_PROFILE

    parser.add_argument("--attitude-profile", choices=tuple(ATTITUDE_PROFILES), default=None,
                        help=f"flight-software profile (default {DEFAULT_PROFILE}: the paper's; bsk-rl-defaults: "
                        "BSK-RL's own satellite defaults)")
    parser.add_argument("--env-option", dest="env_options", action="append", type=key_value, default=None,
                        metavar="KEY=VALUE",
                        help="any EnvConfig field, e.g. servo_P=30, control_period_s=1, randomize_geometry=False, "
                        "settle_rate_tolerance_rad_s=inf (repeatable)")


def env_overrides(args: argparse.Namespace) -> dict:
    """The EnvConfig fields given by :func:`add_env_arguments`'s flags (unknown names raise)."""
    import dataclasses

    from tipcue.env.config import EnvConfig

    out = dict(getattr(args, "env_options", None) or [])
    if getattr(args, "attitude_profile", None) is not None:
        out["attitude_profile"] = args.attitude_profile
    known = {f.name for f in dataclasses.fields(EnvConfig)}
    unknown = sorted(set(out) - known)
    if unknown:
        raise ValueError(f"unknown EnvConfig fields {unknown} in --env-option; the fields are {sorted(known)}")
    return out
