"""``RecordVideo``: Gymnasium's video recorder, keeping every frame of a steady-rate episode."""

from __future__ import annotations

import numpy as np
from gymnasium.wrappers import RecordVideo as _GymnasiumRecordVideo


class RecordVideo(_GymnasiumRecordVideo):
    """:class:`gymnasium.wrappers.RecordVideo` for tipcue's Gymnasium view (moviepy comes with
    ``tipcue[render]``). Make the env with ``render_mode="rgb_array_list"``: every recorded step then
    adds all the frames drawn every ``EnvConfig.render_interval_s`` of simulated time during it, so
    the video runs at a steady ``render_interval_s * fps`` simulated seconds per video second.
    (Gymnasium's own class keeps only the last frame of such a list, and with ``"rgb_array"`` one
    frame per decision: steps last from 1 s to minutes of simulated time.)

        env = RecordVideo(tipcue.make_gym_env(n_satellites=3, render_mode="rgb_array_list",
                                              render_interval_s=20.0), "videos", episode_trigger=lambda e: True)
    """

    def _capture_frame(self):
        frames = self.env.render()
        frames = frames if isinstance(frames, list) else [frames]
        if not all(isinstance(f, np.ndarray) for f in frames):
            raise ValueError(
                f"RecordVideo needs render() to return frames (render_mode 'rgb_array' or 'rgb_array_list'), "
                f"got {type(frames[0]).__name__}"
            )
        self.recorded_frames.extend(frames)
