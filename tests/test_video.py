"""Offscreen video on a small box model: frames, overlay, errors, parallel workers, stopping."""

import itertools
import os
import signal
import subprocess
import sys
import time

import imageio_ffmpeg
import mujoco
import numpy as np
import pytest

from stewart.core.errors import ConfigError
from stewart.output.report import RunRecord, write_report
from stewart.output.video import (
    Panel,
    RenderError,
    Track,
    frame_times,
    nearest_samples,
    render_run,
    render_tracks,
    render_video,
)
from stewart.output.video.painter import Painter, camera_spec
from stewart.output.video.parallel import paint_in_process, paint_in_workers
from stewart.output.video.quality import FAST, HIGH
from stewart.output.video.views import grid_layout, view_frames
from stewart.sim.result import SimulationResult

pytestmark = pytest.mark.video

BOX_XML = """
<mujoco>
  <visual><global offwidth="320" offheight="240"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".2 .3 .4" rgb2=".8 .8 .8" width="64" height="64"/>
    <material name="grid" texture="grid" texrepeat="4 4" reflectance="0.2"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" castshadow="true"/>
    <geom type="plane" size="2 2 .1" material="grid"/>
    <camera name="side" pos="0 -3 1.2" xyaxes="1 0 0 0 .35 1"/>
    <body name="box" pos="0 0 .3">
      <joint name="slide" type="slide" axis="1 0 0"/>
      <joint name="spin" type="hinge" axis="0 0 1"/>
      <geom type="box" size=".25 .15 .15" rgba=".9 .2 .1 1"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def box_model():
    return mujoco.MjModel.from_xml_string(BOX_XML)


def _motion(n=101, duration=1.0):
    t = np.linspace(0, duration, n)
    return t, np.c_[1.2 * np.sin(2 * np.pi * t / duration), 3.0 * t]


def _read_back(path):
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen]
    return meta, frames


def test_frame_times_and_nearest_samples():
    t = np.arange(0, 0.96, 0.01)  # 0 .. 0.95 s
    ft = frame_times(t, 10)
    assert len(ft) == 10 and ft[-1] == pytest.approx(0.9)  # floor(0.95 * 10) + 1
    assert len(frame_times(np.linspace(0, 2, 7), 30)) == 61  # 2 s exactly: the last frame is kept
    np.testing.assert_array_equal(nearest_samples(np.array([0.0, 1.0, 2.0]), np.array([0.4, 0.6, 1.9, 5.0])),
                                  [0, 1, 2, 2])


def test_render_video_frames_not_blank_and_moving(box_model, tmp_path):
    t, qpos = _motion()
    err = np.linspace(0, 5, t.size)
    info = render_video(box_model, qpos, t, tmp_path / "box.mp4", fps=20, width=160, height=120,
                        camera="side", overlay={"error [mm]": err})
    assert info.frames == info.planned == 21 and info.complete and (info.width, info.height) == (160, 120)
    meta, frames = _read_back(info.path)
    assert len(frames) == 21
    assert meta["codec"].startswith("h264") and "yuv420p" in meta["pix_fmt"]
    assert all(f.std() > 10 for f in frames)
    # the box moves: consecutive frames differ, first and middle differ a lot
    diffs = [np.abs(a.astype(int) - b.astype(int)).mean() for a, b in itertools.pairwise(frames)]
    assert min(diffs) > 0.2
    assert np.abs(frames[0].astype(int) - frames[5].astype(int)).mean() > 2
    # the overlay corner is dark with bright text, unlike the plain scene
    corner = frames[10][:12, :60]
    assert corner.mean() < frames[10].mean() and corner.max() > 150
    assert list(tmp_path.iterdir()) == [info.path]  # no partial file left
    assert set(info.timing) >= {"wall_s", "render_s", "overlay_s", "encode_cpu_s", "workers"}


def test_free_camera_default(box_model, tmp_path):
    model = mujoco.MjModel.from_xml_string(BOX_XML.replace('<camera name="side"', '<!-- camera').replace(
        'xyaxes="1 0 0 0 .35 1"/>', "-->"))
    assert model.ncam == 0
    t, qpos = _motion(11, 0.2)
    info = render_video(model, qpos, t, tmp_path / "free.mp4", fps=10, width=64, height=48)
    _, frames = _read_back(info.path)
    assert len(frames) == 3 and frames[0].std() > 5


def test_bad_arguments(box_model, tmp_path):
    t, qpos = _motion(11)
    with pytest.raises(ConfigError, match="even"):
        render_video(box_model, qpos, t, tmp_path / "a.mp4", width=161, height=120)
    with pytest.raises(ConfigError, match="4096"):
        render_video(box_model, qpos, t, tmp_path / "a.mp4", width=5000, height=120)
    with pytest.raises(ConfigError, match="side"):
        render_video(box_model, qpos, t, tmp_path / "a.mp4", width=64, height=48, camera="top")
    with pytest.raises(ConfigError, match="qpos"):
        render_video(box_model, qpos[:, :1], t, tmp_path / "a.mp4", width=64, height=48)
    with pytest.raises(ConfigError, match=".mp4"):
        render_video(box_model, qpos, t, tmp_path / "a.gif", width=64, height=48)
    with pytest.raises(ConfigError, match="quality"):
        render_video(box_model, qpos, t, tmp_path / "a.mp4", width=64, height=48, quality="ultra")
    with pytest.raises(ConfigError, match="workers"):
        render_video(box_model, qpos, t, tmp_path / "a.mp4", width=64, height=48, workers=0)
    assert list(tmp_path.iterdir()) == []


def test_a_view_larger_than_the_models_framebuffer_renders(box_model, tmp_path):
    # the renderer sizes the offscreen framebuffer to the view (BOX_XML says 320x240)
    t, qpos = _motion(3, 0.1)
    info = render_video(box_model, qpos, t, tmp_path / "big.mp4", fps=10, width=400, height=300)
    _, frames = _read_back(info.path)
    assert frames[0].shape == (300, 400, 3) and frames[0].std() > 10
    assert box_model.vis.global_.offwidth == 320  # the caller's model is not changed


def test_missing_gl_raises_render_error(box_model, tmp_path, monkeypatch):
    def no_gl(*a, **k):
        raise RuntimeError("eglInitialize failed")

    monkeypatch.setattr(mujoco, "Renderer", no_gl)  # what a machine without EGL does at context creation
    t, qpos = _motion(11)
    with pytest.raises(RenderError, match="libegl1 libegl-mesa0 libgl1-mesa-dri") as exc:
        render_video(box_model, qpos, t, tmp_path / "a.mp4", width=64, height=48)
    assert "report" in str(exc.value)
    assert list(tmp_path.iterdir()) == []


def _painted(box_model, quality, t, qpos, width=96, height=72):
    track = Track(t=t, qpos=qpos)
    layout = grid_layout(1, width, height, False)
    view = view_frames(box_model, track, frame_times(t, 10), layout)
    painter = Painter(box_model, [view], layout, quality, camera_spec(box_model, "side"))
    out = np.empty((height, width, 3), np.uint8)
    try:
        return painter.paint(1, out).copy()
    finally:
        painter.close()


def test_high_quality_is_the_scenes_own_look(box_model):
    """--quality high renders what mujoco.Renderer renders with the model's settings (shadows,
    reflections, its multisampling): the same pixels outside the text box; fast differs."""
    t, qpos = _motion(11)
    high = _painted(box_model, HIGH, t, qpos)
    fast = _painted(box_model, FAST, t, qpos)
    model = mujoco.MjModel.from_xml_string(BOX_XML)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos[1]  # frame 1 at 10 fps = t 0.1 s = sample 1
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, height=72, width=96) as renderer:
        for _ in range(2):  # a new context's first frame differs in a few pixels (painter.py)
            renderer.update_scene(data, camera="side")
            plain = renderer.render()
    below_text = slice(40, None)  # the text box holds 2 lines of 9 px glyphs at the top
    np.testing.assert_array_equal(high[below_text], plain[below_text])
    assert np.abs(fast[below_text].astype(int) - plain[below_text]).mean() > 1.0  # no shadow, no reflection


def test_workers_paint_the_same_frames_in_order(box_model):
    """Frames from 2 worker processes arrive in order and equal those painted in this process;
    should_stop turning true stops them (here after 15 of 21 frames)."""
    import pickle

    t, qpos = _motion(41, 2.0)
    track = Track(t=t, qpos=qpos, overlay={"x [m]": qpos[:, 0]})
    layout = grid_layout(1, 64, 48, False)
    times = frame_times(t, 10)
    job = pickle.dumps((box_model, [view_frames(box_model, track, times, layout)], layout, FAST,
                        camera_spec(box_model, "side")))
    here, there = [], []
    paint_in_process(job, len(times), (48, 64, 3), lambda k, f: here.append((k, f.copy())), lambda: False)
    stats = paint_in_workers(job, len(times), (48, 64, 3), 2, lambda k, f: there.append((k, f.copy())),
                             lambda: len(there) >= 15)
    assert len(here) == len(times) == 21 and stats.frames == 15 and stats.stopped
    assert [k for k, _ in there] == list(range(15))
    for (_, a), (_, b) in zip(here[:15], there, strict=True):
        np.testing.assert_array_equal(a, b)


def test_stopping_keeps_a_playable_file_of_the_frames_so_far(box_model, tmp_path):
    t, qpos = _motion(101, 5.0)
    seen = []
    info = render_video(box_model, qpos, t, tmp_path / "v.mp4", fps=10, width=64, height=48, workers=1,
                        progress=lambda done, total: seen.append((done, total)), should_stop=lambda: len(seen) >= 7)
    assert seen[:3] == [(1, 51), (2, 51), (3, 51)]
    assert not info.complete and info.frames == 7 and info.planned == 51
    _, frames = _read_back(info.path)
    assert len(frames) == 7
    assert list(tmp_path.iterdir()) == [info.path]


def test_keyboard_interrupt_keeps_the_frames_so_far(box_model, tmp_path):
    t, qpos = _motion(101, 5.0)

    def progress(done, total):
        if done == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        render_video(box_model, qpos, t, tmp_path / "v.mp4", fps=10, width=64, height=48, workers=1,
                     progress=progress)
    _, frames = _read_back(tmp_path / "v.mp4")
    assert len(frames) == 5


def test_tracks_side_by_side_with_charts(box_model, tmp_path):
    """Two tracks: a 2x1 grid of views of the given size, each with its chart under the scene and
    a cursor that moves right with time; the track that ends early holds its last state."""
    t, qpos = _motion(101, 2.0)
    short = 51  # the second run stopped at 1 s
    tracks = [Track(t=t, qpos=qpos, name="a", panels=(Panel("x [m]", t, qpos[:, 0]),)),
              Track(t=t[:short], qpos=qpos[:short], name="b", panels=(Panel("x [m]", t[:short], qpos[:short, 0]),),
                    status="failed")]
    info = render_tracks(box_model, tracks, tmp_path / "grid.mp4", fps=10, width=320, height=240, camera="side")
    assert (info.width, info.height) == (640, 240) and info.frames == 21
    _, frames = _read_back(info.path)
    scene_h = 240 - 72  # the chart is 30 % of the view
    row = [f[scene_h + 10, :320].astype(int) for f in frames]
    # the yellow cursor: (R + G) / 2 - B ~170 grey levels, ~90 where H.264's half-resolution
    # colour blends it with the axis at t = 0; the chart's greys and whites are within +-10
    cursor = [np.flatnonzero((r[:, 0] + r[:, 1]) / 2 - r[:, 2] > 60) for r in row]
    assert cursor[0].size and cursor[-1].size and cursor[-1].mean() - cursor[0].mean() > 200
    right = [f[:scene_h, 320 + 160:] for f in frames]  # b's scene, right of its text box
    assert np.abs(right[-1].astype(int) - right[-2].astype(int)).mean() < 1.0  # b ended: frozen
    left = [f[:scene_h, 160:320] for f in frames]
    assert np.abs(left[-1].astype(int) - left[-4].astype(int)).mean() > 1.0  # a still moves


def test_render_run_from_report(box_model, tmp_path):
    t, qpos = _motion(41, 0.4)
    z = np.zeros((t.size, 1))
    res = SimulationResult(t=t, ref=z, ref_vel=z, pos=z + 1e-3, vel=z, u=z, physics_dt=1e-3, control_dt=1e-2,
                           qpos=qpos)
    out = write_report(tmp_path / "run", scenario_name="box", description="", runs=[RunRecord("pid", "pid", res)],
                       t_start_s=0.0, band_m=1e-3, model_info={"xml": "inline box"}, figures=False)
    seen = {}

    def loader(**kw):
        seen.update(kw)
        return box_model

    info = render_run(out, fps=10, width=96, height=72, loader=loader)
    assert seen == {"xml": "inline box"} and info.path == out / "video.mp4"
    _, frames = _read_back(info.path)
    assert len(frames) == 5
    with pytest.raises(ConfigError, match="pid"):
        render_run(out, run="afsmc", loader=loader)


def test_headless_default_works_when_mujoco_was_imported_first(tmp_path):
    # the CLI imports the simulation (and mujoco, which then picks GLFW) before stewart.output.video
    code = (
        "import mujoco, numpy as np\n"
        "from stewart.output.video import render_video\n"
        "m = mujoco.MjModel.from_xml_string(open('box.xml').read())\n"
        "info = render_video(m, np.zeros((3, m.nq)), np.array([0, .1, .2]), 'v.mp4', fps=10, width=32, height=24)\n"
        "print(info.frames)\n"
    )
    (tmp_path / "box.xml").write_text(BOX_XML)
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY",
                                                            "PYOPENGL_PLATFORM")}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "3"


def test_ctrl_c_in_a_terminal_finishes_the_file(tmp_path):
    """SIGINT to the whole process group (what a terminal's Ctrl-C does) while 2 workers render:
    the workers and ffmpeg ignore it, the caller stops and finishes the file with the frames so far."""
    code = (
        "import signal, sys, mujoco, numpy as np\n"
        # A terminal's process starts with Ctrl-C at Python's handler; a suite run as a background
        # job (`bash .ci/run &`) hands its children SIGINT ignored, and Python then keeps it ignored.
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "from stewart.output.video import render_video\n"
        "m = mujoco.MjModel.from_xml_string(open('box.xml').read())\n"
        "t = np.linspace(0, 100, 1001); q = np.c_[np.sin(t), t]\n"
        "def progress(done, total):\n"
        "    if done == 3: print('started', flush=True)\n"
        "try:\n"
        "    render_video(m, q, t, 'v.mp4', fps=10, width=64, height=48, workers=2, progress=progress)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', flush=True)\n"
    )
    (tmp_path / "box.xml").write_text(BOX_XML)
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=tmp_path, stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    assert proc.stdout.readline().strip() == "started"
    os.killpg(proc.pid, signal.SIGINT)
    sent = time.monotonic()
    out, _ = proc.communicate(timeout=60)
    print(f"stopped {time.monotonic() - sent:.2f} s after SIGINT")  # measured, not asserted (shared machines)
    assert out.strip() == "interrupted" and proc.returncode == 0
    _, frames = _read_back(tmp_path / "v.mp4")
    assert 3 <= len(frames) < 1001
    assert sorted(p.name for p in tmp_path.iterdir()) == ["box.xml", "v.mp4"]


def test_ffmpeg_failing_is_a_render_error_and_leaves_nothing(tmp_path):
    """ffmpeg gone mid-video (e.g. the disk filled): RenderError (exit 4 in the CLI, report kept)
    and no partial file."""
    from stewart.output.video.encoder import Mp4Writer

    writer = Mp4Writer(tmp_path / "x.mp4", 16, 16, 10)
    writer._proc.kill()
    writer._proc.wait()
    with pytest.raises(RenderError, match="ffmpeg"):
        for _ in range(1000):  # the pipe's buffer takes the first frames
            writer.write(bytes(16 * 16 * 3))
    writer.abort()
    assert list(tmp_path.iterdir()) == []
