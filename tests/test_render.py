"""Offscreen rendering: headless frames, what they show, the GL backend rule and the outputs.

These tests need a headless OpenGL backend (EGL or OSMesa, Debian packages libegl1 libopengl0
libgl1-mesa-dri / libosmesa6, which the set-up installs); they skip, saying so, only where
neither exists.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tipcue
from tipcue import orbit
from tipcue.attitude import mrp_to_quat

REPO = Path(__file__).resolve().parents[1]
TIPCUE = str(Path(sys.executable).parent / "tipcue")

render = pytest.importorskip("tipcue.render")
try:
    BACKEND = render.gl_backend()
except render.GLBackendError as exc:  # pragma: no cover - CI installs the packages
    pytest.skip(f"no headless OpenGL backend: {exc}", allow_module_level=True)

from tipcue.render import scene  # noqa: E402
from tipcue.render.slew import nadir_state, render_slew  # noqa: E402


def _run(code: str, **env_overrides) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env.update(env_overrides)
    return subprocess.run([sys.executable, "-c", code], env=env, cwd=REPO, capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def renderer():
    r = scene.SceneRenderer(1, 160, 120)
    yield r
    r.close()


@pytest.fixture(scope="module")
def movie(renderer):
    """A slew from nadir to a target 42 deg off nadir, held 30 s after the image (boresight view)."""
    return render_slew(renderer=renderer, width=160, height=120, camera="boresight", hud=False,
                       hold_before_s=3, hold_after_s=30)  # fmt: skip


@pytest.fixture(scope="module")
def env():
    e = tipcue.parallel_env(n_satellites=2, target_rate_per_hour=1000.0, episode_orbits=0.5, render_mode="rgb_array")
    obs, infos = e.reset(seed=3)
    from tipcue.policies import GreedyPolicy

    policy = GreedyPolicy()
    while e.agents and (len(e.sim.log.images) < 3 or e.sim.t_s < 600):
        deciding = [a for a in e.agents if infos[a]["needs_action"]]
        acts = policy(np.stack([obs[a]["observation"] for a in deciding]),
                      {"action_mask": np.stack([obs[a]["action_mask"] for a in deciding])})  # fmt: skip
        obs, _, _, _, infos = e.step(dict(zip(deciding, acts.tolist())))
    yield e
    e.close()


# ----------------------------------------------------------------------------- env.render()
def test_env_render_frame_shape_dtype_and_not_blank(env):
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert frame.std() > 20.0  # not one colour
    assert len(np.unique(frame.reshape(-1, 3) // 16, axis=0)) > 40
    assert (frame.reshape(-1, 3).max(axis=1) < 8).mean() > 0.05  # black space above the Earth's limb
    for camera, size in (("boresight", (84, 84)), ("both", (320, 240)), ("chase", (84, 84))):
        env.render_options = {"camera": camera, "width": size[0], "height": size[1]}
        f = env.render()
        assert f.shape == (size[1], size[0], 3) and f.dtype == np.uint8
        assert f.std() > 3.0
    env.render_options = {"camera": "periscope"}
    with pytest.raises(ValueError, match="camera"):
        env.render()
    env.render_options = {}


def test_env_render_shows_the_satellite_in_the_chase_view(env):
    env.render_options = {"camera": "chase", "width": 160, "height": 120}
    env.render()
    rend = env._renderer._renderer
    seg = rend.render(None, "chase", 0, width=160, height=120, segmentation=True)
    mask = rend.satellite_mask(seg, 0)
    assert 0.02 < mask.mean() < 0.5  # the satellite is in the picture, not filling it
    ys, xs = np.nonzero(mask)
    assert abs(xs.mean() - 80) < 30 and abs(ys.mean() - 60) < 30  # ... near its centre
    env.render_options = {}


@pytest.mark.slow  # a subprocess
def test_rendering_off_creates_no_renderer():
    code = (
        "import sys, numpy as np, tipcue\n"
        "for mode in (None, 'rgb_array'):\n"
        "    env = tipcue.parallel_env(n_satellites=2, episode_orbits=0.1, render_mode=mode)\n"
        "    obs, infos = env.reset(seed=0)\n"
        "    for _ in range(3):\n"
        "        acts = {a: 32 for a in env.agents if infos[a]['needs_action']}\n"
        "        obs, r, te, tr, infos = env.step(acts)\n"
        "    assert env._renderer is None\n"
        "    if mode is None:\n"
        "        assert env.render() is None\n"
        "        assert env._renderer is None\n"
        "loaded = [m for m in sys.modules if m.startswith(('tipcue.render', 'OpenGL', 'matplotlib', 'imageio'))]\n"
        "print(loaded)\n"
    )
    out = _run(code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_render_before_reset_raises():
    e = tipcue.parallel_env(n_satellites=1, episode_orbits=0.1, render_mode="rgb_array")
    with pytest.raises(RuntimeError, match="reset"):
        e.render()


# ----------------------------------------------------------------------------- what the frames show
def test_satellite_pixels_move_during_a_slew(renderer):
    mv = render_slew(renderer=renderer, width=160, height=120, camera="chase", hud=False,
                     hold_before_s=4, max_slew_s=20, hold_after_s=0, wheel_slowdown=None)  # fmt: skip
    assert mv.image_frame == -1 and len(mv.frames) == 25
    # Re-render the recorded poses as segmentation: where is the satellite in the picture?
    masks = []
    for k in (0, 3, 3 + 10, 3 + 20):
        seg = renderer.render(mv.states[k], "chase", 0, segmentation=True)
        masks.append(renderer.satellite_mask(seg, 0))

    def iou(a, b):
        return (a & b).sum() / max(1, (a | b).sum())

    assert all(m.sum() > 200 for m in masks)
    assert iou(masks[0], masks[1]) > 0.97  # nadir hold: the satellite stands still in the chase view
    assert iou(masks[1], masks[3]) < 0.8  # 20 s into the slew it has turned
    assert not np.array_equal(mv.frames[3], mv.frames[23])


def _target_centroid_offset_deg(renderer, width, height):
    seg = renderer.render(None, "boresight", 0, width=width, height=height, segmentation=True)
    mask = (seg[..., 1] == int(0)) & (seg[..., 0] == 0)  # marker of target 0 (mjOBJ_UNKNOWN = 0)
    if not mask.any():
        return None, mask
    ys, xs = np.nonzero(mask)
    dx, dy = xs.mean() + 0.5 - width / 2, ys.mean() + 0.5 - height / 2
    f_px = (height / 2) / math.tan(math.radians(renderer.model.cam_fovy[renderer._bore_cam[0]]) / 2)
    return math.degrees(math.atan(math.hypot(dx, dy) / f_px)), mask


def test_boresight_camera_centres_the_target_once_settled(movie, renderer):
    assert movie.image_frame > 0
    # Settled 30 s after the image: the flight software's error is a fraction of a degree ...
    assert movie.error_deg[-1] < 0.3
    # ... and the target marker is at the centre of the imager's picture (the last pose is the
    # movie's last frame).
    offset_deg, mask = _target_centroid_offset_deg(renderer, 160, 120)
    assert mask.sum() > 30
    assert offset_deg < 0.5, offset_deg  # 4 px of the 160 px, 20 deg picture
    assert abs(offset_deg - movie.error_deg[-1]) < 0.25
    # In the RGB frame those pixels show the marker in the imaging satellite's colour (brightened).
    shown = movie.frames[-1][mask].astype(float).mean(axis=0)
    color = np.asarray(renderer.colors[0][:3])
    np.testing.assert_allclose(shown / shown.sum(), color / color.sum(), atol=0.06)


def test_boresight_offset_matches_the_attitude_error_while_slewing(renderer):
    # Frame by frame the marker's angle from the image centre is the flight software's error.
    for max_slew in (40, 50):
        mv = render_slew(renderer=renderer, width=160, height=120, camera="boresight", hud=False,
                         hold_before_s=0, max_slew_s=max_slew, hold_after_s=0)  # fmt: skip
        offset_deg, mask = _target_centroid_offset_deg(renderer, 160, 120)
        err = mv.error_deg[-1]
        assert 1.0 < err < 8.0
        assert mask.sum() > 20
        assert abs(offset_deg - err) < 0.1 * err + 0.2, (offset_deg, err)
    # At the start of the slew the target is 42 deg off the boresight: out of the 20 deg picture.
    mv = render_slew(renderer=renderer, width=160, height=120, camera="boresight", hud=False,
                     hold_before_s=0, max_slew_s=0, hold_after_s=0)  # fmt: skip
    assert mv.error_deg[0] > 40
    assert _target_centroid_offset_deg(renderer, 160, 120)[0] is None


def test_the_image_frame_marks_the_target_magenta_and_the_ray_green(renderer):
    mv = render_slew(renderer=renderer, width=160, height=120, camera="chase", hud=False, hold_after_s=0)
    f = mv.frames[mv.image_frame]
    magenta = (f[..., 0] > 230) & (f[..., 1] < 40) & (f[..., 2] > 230)
    green = (f[..., 1] > 200) & (f[..., 0] < 80) & (f[..., 2] < 120)
    assert magenta.sum() > 3 and green.sum() > 3


def test_earth_texture_is_where_it_belongs(renderer):
    """Nadir views over the Sahara, the Pacific and Greenland show the texture's colours of those places."""
    import imageio.v3 as iio

    tex = iio.imread(render.scene.model_path(scene.EARTH_TEXTURE)).astype(float)[..., :3]
    places = {"sahara": (23.0, 12.0), "pacific": (0.0, -150.0), "greenland": (74.0, -40.0)}

    def chroma(rgb):
        rgb = np.asarray(rgb, float)
        return rgb / max(1e-6, rgb.sum())

    seen, expected = {}, {}
    for name, (lat, lon) in places.items():
        u = orbit.latlon_to_ecef(math.radians(lat), math.radians(lon)) / orbit.R_EARTH_M
        east = np.cross([0.0, 0.0, 1.0], u)
        east /= np.linalg.norm(east)
        r = u * (orbit.R_EARTH_M + 800e3)
        v = np.cross(u, east) * 7450.0  # any velocity across the vertical
        sigma, _ = nadir_state(r, v)
        qpos = np.concatenate([mrp_to_quat(sigma), np.zeros(3)])
        st = scene.SceneState(t_s=0.0, theta_rad=0.0, r_eci_m=r[None], v_eci_m_s=v[None], qpos=qpos)
        img = renderer.render(st, "boresight", 0, width=64, height=48, markers=False)
        seen[name] = chroma(img[18:30, 26:38].reshape(-1, 3).mean(axis=0))
        h, w = tex.shape[:2]
        row, col = int((90.0 - lat) / 180.0 * h), int((lon + 180.0) / 360.0 * w)
        expected[name] = chroma(tex[row - 4 : row + 5, col - 4 : col + 5].reshape(-1, 3).mean(axis=0))
    for name in places:
        best = min(places, key=lambda other: np.abs(seen[name] - expected[other]).sum())
        assert best == name, (name, seen, expected)
    assert seen["sahara"][0] > seen["sahara"][2]  # tan: more red than blue
    assert seen["pacific"][2] > seen["pacific"][0]  # ocean: more blue than red


def test_wheel_marks_turn(renderer):
    mv = render_slew(renderer=renderer, width=160, height=120, camera="chase", hud=False,
                     hold_before_s=2, max_slew_s=0, hold_after_s=0)  # fmt: skip
    # Nadir hold: the bus stands still in the chase view, only the wheel marks move.
    diff = np.abs(mv.frames[0].astype(int) - mv.frames[1].astype(int)).sum(axis=-1) > 30
    assert 0 < diff.sum() < 0.02 * diff.size


# ----------------------------------------------------------------------------- the GL backend rule
def test_backend_rule_sets_mujoco_gl_before_mujoco_is_imported():
    out = _run(
        "import os, sys, tipcue.render as r\n"
        "print(r.gl_backend(), os.environ.get('MUJOCO_GL'), 'mujoco' in sys.modules)\n"
    )
    assert out.returncode == 0, out.stderr
    backend, env_value, mujoco_loaded = out.stdout.split()
    assert backend in ("egl", "osmesa") and env_value == backend and mujoco_loaded == "False"


@pytest.mark.slow  # a subprocess
def test_renders_headless_when_mujoco_was_imported_first():
    # mujoco imported first (as the environment does) picks its default (GLFW, no display here);
    # tipcue's renderer makes its own headless context regardless and leaves MUJOCO_GL alone.
    code = (
        "import os, mujoco, tipcue\n"
        "env = tipcue.parallel_env(n_satellites=1, episode_orbits=0.1, render_mode='rgb_array')\n"
        "env.reset(seed=1)\n"
        "f = env.render()\n"
        "import tipcue.render as r\n"
        "print(f.shape, f.dtype, int(f.std() > 10), r.gl_backend(), os.environ.get('MUJOCO_GL'))\n"
    )
    out = _run(code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-3:][0] == "1"
    assert out.stdout.strip().endswith("None")


@pytest.mark.slow  # a subprocess
@pytest.mark.skipif(not render.gl.probe_osmesa()[0], reason="libosmesa6 is not installed")
def test_osmesa_backend_renders_the_same_scene():
    code = (
        "import tipcue.render as r\n"
        "from tipcue.render.slew import render_slew\n"
        "mv = render_slew(width=64, height=48, camera='boresight', hud=False,\n"
        "                 hold_before_s=0, max_slew_s=0, hold_after_s=0)\n"
        "print(r.gl_backend(), mv.frames[0].shape, int(mv.frames[0].std() > 2))\n"
    )
    out = _run(code, MUJOCO_GL="osmesa")
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["osmesa", "(48,", "64,", "3)", "1"]


def test_no_backend_is_a_clear_error_naming_the_debian_packages(monkeypatch):
    gl = render.gl
    monkeypatch.setattr(gl, "_chosen", None)
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(gl, "_pyopengl_platform", lambda: None)
    monkeypatch.setattr(gl, "probe_egl", lambda: (False, "libEGL.so.1 not found"))
    monkeypatch.setattr(gl, "probe_osmesa", lambda: (False, "libOSMesa not found"))
    with pytest.raises(gl.GLBackendError) as info:
        gl.gl_backend()
    for package in ("libegl1", "libopengl0", "libgl1-mesa-dri", "libosmesa6"):
        assert package in str(info.value)
    monkeypatch.setattr(gl, "_chosen", None)
    monkeypatch.setenv("MUJOCO_GL", "vulkan")
    with pytest.raises(gl.GLBackendError, match="MUJOCO_GL"):
        gl.gl_backend()


# ----------------------------------------------------------------------------- figure and CLI
def test_constellation_figure_at_any_time(env, tmp_path):
    from tipcue.render.env_view import target_status

    sim = env.sim
    status = target_status(sim)
    appeared = sim.targets.appear_time_s <= sim.t_s
    assert (status >= scene.UNKNOWN).sum() == appeared.sum()
    assert (status == scene.IMAGED).sum() == int(sim.ledger.imaged.sum()) > 0
    known = sim.knowledge.known.any(axis=0) & ~sim.ledger.imaged & appeared
    assert (status == scene.KNOWN).sum() == known.sum()
    fig = render.constellation_figure(env)
    assert fig.axes and "targets appeared" in fig.axes[0].get_title()
    path = render.save_constellation_figure(env, tmp_path / "c.png")
    import imageio.v3 as iio

    img = iio.imread(path)
    assert img.shape[0] > 400 and img.shape[1] > 800 and img.std() > 20


@pytest.mark.slow  # tipcue render in a subprocess: a PNG, an MP4 and the figure
def test_cli_render_writes_png_mp4_and_the_figure(tmp_path):
    out = subprocess.run(
        [TIPCUE, "render", "--out", str(tmp_path), "--width", "160", "--height", "120", "--sats", "2",
         "--orbits", "0.3", "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    names = sorted(Path(p).name for p in report["files"])
    assert names == ["constellation.png", "slew.mp4", "slew.png"]
    import imageio.v3 as iio

    png = iio.imread(tmp_path / "slew.png")
    assert png.shape == (120, 160, 3)
    video = iio.imread(tmp_path / "slew.mp4")
    assert video.shape == (report["slew"]["frames"], 120, 160, 3)
    assert report["slew"]["frames"] > 40 and report["slew"]["error_at_image_deg"] < 2.3
    assert report["slew"]["elevation_at_image_deg"] >= 58.0


def test_write_video_gif_and_mp4(movie, tmp_path):
    import imageio.v3 as iio

    from tipcue.render.video import write_video

    frames = movie.frames[:10]
    gif = write_video(frames, tmp_path / "m.gif", fps=10)
    back = iio.imread(gif)
    assert back.shape[0] == 10 and back.shape[1:3] == (120, 160)
    odd = [f[:119, :159] for f in frames]  # H.264 wants even sizes: padded
    mp4 = write_video(odd, tmp_path / "m.mp4", fps=10)
    assert iio.imread(mp4).shape == (10, 120, 160, 3)
    with pytest.raises(ValueError, match="mp4"):
        write_video(frames, tmp_path / "m.avi")
