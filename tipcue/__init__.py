"""tipcue: a fast, faithful MuJoCo testbed for autonomous tip-and-cue Earth-observing constellations."""

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("tipcue")
except _metadata.PackageNotFoundError:  # running from a checkout that is not installed
    __version__ = "0.0.0+checkout"

__all__ = ["__version__"]
