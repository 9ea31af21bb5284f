"""Writing frames: PNG pictures, MP4 (imageio + imageio-ffmpeg, which ships its own ffmpeg) or GIF."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tipcue.checks import Limits

VIDEO_FORMATS = ("mp4", "gif")
#: Movie frames per second (tipcue render's --fps too).
FPS_LIMITS = Limits(0.0, 240.0, low_open=True)


def _imageio():
    try:
        import imageio.v2 as iio2
        import imageio.v3 as iio3
    except ImportError as exc:
        raise ImportError("writing pictures and videos needs imageio: pip install 'tipcue[render]'") from exc
    return iio2, iio3


def write_png(frame: np.ndarray, path) -> Path:
    """Write one ``uint8 [H, W, 3]`` frame as a PNG."""
    _, iio3 = _imageio()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio3.imwrite(path, np.asarray(frame, dtype=np.uint8))
    return path


def _even(frame: np.ndarray) -> np.ndarray:
    h, w = frame.shape[:2]
    return np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge") if (h % 2 or w % 2) else frame


def write_video(frames, path, fps: float = 15.0) -> Path:
    """Write ``frames`` (``uint8 [H, W, 3]`` each) as an MP4 (H.264, yuv420p: plays everywhere) or a
    GIF (looping), chosen by the suffix of ``path``."""
    iio2, iio3 = _imageio()
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in VIDEO_FORMATS:
        raise ValueError(f"video path must end in one of {['.' + f for f in VIDEO_FORMATS]}, got {path.name!r}")
    if not frames:
        raise ValueError("no frames to write")
    FPS_LIMITS.check(fps, "fps")
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "gif":
        iio3.imwrite(path, np.stack(frames), duration=1000.0 / fps, loop=0)
        return path
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError as exc:
        raise ImportError("writing MP4 needs imageio-ffmpeg (pip install imageio-ffmpeg), or write a .gif") from exc
    writer = iio2.get_writer(path, fps=fps, codec="libx264", quality=8, pixelformat="yuv420p", macro_block_size=1)
    try:
        for frame in frames:
            writer.append_data(_even(np.asarray(frame, dtype=np.uint8)))
    finally:
        writer.close()
    return path
