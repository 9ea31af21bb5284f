"""The window of ``render_mode="human"``: the env's frames (the same as ``"rgb_array"``'s) in a
matplotlib figure.

matplotlib, not MuJoCo's viewer: the frames are tipcue's composed scene (Earth, markers, the
boresight inset), which MuJoCo's viewer does not draw; matplotlib is in the ``render`` extra
already and opens a window with whatever GUI toolkit is installed (Tk ships with most Pythons).
"""

from __future__ import annotations

import numpy as np

from tipcue.env.parallel import display_available

_USE_INSTEAD = (
    "make the env with render_mode='rgb_array' (frames as arrays) or 'rgb_array_list' "
    "(frames at a steady simulated rate, e.g. for tipcue.render.RecordVideo)"
)


class FrameWindow:
    """One figure window showing ``uint8 [H, W, 3]`` frames, at most ``fps`` a second. Made only
    where a window can open: otherwise a ``RuntimeError`` says why and what to use instead."""

    def __init__(self, title: str, fps: float):
        if not display_available():
            raise RuntimeError(
                "render_mode='human' opens a window, and no display is available (DISPLAY and "
                f"WAYLAND_DISPLAY are unset); {_USE_INSTEAD}"
            )
        try:
            import matplotlib
            from matplotlib.backends import BackendFilter, backend_registry
        except ImportError:
            raise RuntimeError(
                "render_mode='human' draws with matplotlib, which is not installed: pip install 'tipcue[render]'"
            ) from None
        import matplotlib.pyplot as plt

        backend = matplotlib.get_backend()
        if backend.lower() not in backend_registry.list_builtin(BackendFilter.INTERACTIVE):
            raise RuntimeError(
                f"render_mode='human' needs a window backend for matplotlib, and it has {backend!r} "
                f"(install Tk or Qt for Python, or set MPLBACKEND); {_USE_INSTEAD}"
            )
        self._plt = plt
        self._title = title
        self._pause_s = 1.0 / float(fps)
        self._figure = None
        self._image = None

    def show(self, frame: np.ndarray) -> None:
        plt = self._plt
        if self._figure is None or not plt.fignum_exists(self._figure.number):  # first, or closed by the user
            self._figure, ax = plt.subplots(num=self._title)
            ax.set_axis_off()
            self._figure.tight_layout(pad=0)
            self._image = ax.imshow(frame)
        else:
            self._image.set_data(frame)
        plt.pause(self._pause_s)  # draws and runs the window's events

    def close(self) -> None:
        if self._figure is not None:
            self._plt.close(self._figure)
            self._figure = None
