"""Where the MJCF assets live, from a checkout and from an installed wheel.

The wheel ships ``models/`` as ``tipcue/models`` (package data, see pyproject.toml); in a source
checkout (plain or editable install) the same files are in the repository's top-level ``models/``.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


def models_dir() -> Path:
    """The directory holding the MJCF files."""
    for candidate in (_PACKAGE_DIR / "models", _PACKAGE_DIR.parent / "models"):
        if (candidate / "satellite.xml").is_file():
            return candidate
    raise FileNotFoundError(
        "tipcue's MJCF models were not found: looked in "
        f"{_PACKAGE_DIR / 'models'} (installed wheel) and {_PACKAGE_DIR.parent / 'models'} (checkout); "
        "reinstall tipcue"
    )


def model_path(name: str = "satellite.xml") -> Path:
    """Path of one MJCF file in the models directory."""
    path = models_dir() / name
    if not path.is_file():
        available = sorted(p.name for p in models_dir().glob("*.xml"))
        raise FileNotFoundError(f"no model {name!r} in {models_dir()}; available: {available}")
    return path
