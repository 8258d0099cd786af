"""`twin video`: frames chosen from a run's ticks, the scene rebuilt from a recording where the twin's geoms
were, and short videos written from a recording and from a scenario, read back with PyAV."""

from pathlib import Path

import numpy as np
import pytest
from conftest import assert_one_line_error, run_cli

from twin.io.video import frame_ticks

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "paper_circle.yaml"


def test_each_frame_shows_the_tick_nearest_its_simulated_time():
    t = np.arange(301) * 0.02  # 6 s at 50 Hz
    ticks = frame_ticks(t, fps=10, speed=1.0)
    assert ticks.size == 61 and ticks[0] == 0 and ticks[-1] == 300
    assert np.array_equal(ticks, np.arange(61) * 5)
    fast = frame_ticks(t, fps=5, speed=4.0)  # 0.8 s of simulation per frame
    assert fast.size == 8 and np.array_equal(fast, np.arange(8) * 40)
    assert frame_ticks(t, fps=30, speed=1.0, duration_s=2.0).size == 61
    thirty = frame_ticks(t, fps=30, speed=1.0)  # 1/30 s does not fall on 20 ms ticks: the nearest
    assert np.all(np.abs(t[thirty] - np.arange(thirty.size) / 30) <= 0.01 + 1e-12)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 3 s run of the circle with a box on it, its recording, and the twin's joint positions at every tick."""
    import mujoco

    from twin.io.recording import write_tracking_recording
    from twin.io.scenario import load_scenario
    from twin.io.video import QposTape
    from twin.studies.tracking import run_tracking

    folder = tmp_path_factory.mktemp("video")
    tape = QposTape()
    result = run_tracking(load_scenario(ROOT / "scenarios" / "circle_obstacle_scan.yaml"), duration_s=3.0,
                          watchers=[tape])
    path = write_tracking_recording(result, folder / "run.rrd", link_latest=False)[0]
    return result, path, tape, mujoco


def test_a_recording_rebuilds_the_scene_where_the_twin_was(recorded):
    """Every recorded geom of the rebuilt scene lies where the twin's geom of that name lay, at each tick (to
    float32, the recording's precision): the bodies' poses and the geoms' offsets read back in the right order."""
    from twin.io.video import recording_scene

    result, path, tape, mujoco = recorded
    scene = recording_scene(path)
    np.testing.assert_allclose(scene.t, result.t, atol=1e-9)  # Rerun keeps nanoseconds
    model, data = tape.model, mujoco.MjData(tape.model)
    mine = mujoco.MjData(scene.model)
    names = [scene.model.geom(g).name for g in range(scene.model.ngeom)]
    robot = [n for n in names if n.startswith("twin/")]
    world = [n for n in names if n.startswith("scene/")]
    assert len(robot) > 10 and world  # the chassis, plates, poles, wheels ...; the box on the circle
    for k in (0, result.t.size // 2, result.t.size - 1):
        data.qpos[:] = tape.rows[k]
        mujoco.mj_kinematics(model, data)
        scene.pose(mine, k)
        for name in robot + world:
            twin_name = name.removeprefix("scene/") if name in world else name.split("/")[-1]
            g, h = scene.model.geom(name).id, model.geom(twin_name).id
            np.testing.assert_allclose(mine.geom_xpos[g], data.geom_xpos[h], atol=2e-6, err_msg=name)
            np.testing.assert_allclose(mine.geom_xmat[g], data.geom_xmat[h], atol=2e-6, err_msg=name)
    np.testing.assert_allclose(scene.base[:, :2], result.plants["twin"].pose.array[:, :2], atol=1e-6)


def _frames(path):
    av = pytest.importorskip("av", reason="needs the video extra: pip install -e '.[video]'")
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
        return stream.average_rate, frames


def _needs_video():
    pytest.importorskip("av", reason="needs the video extra: pip install -e '.[video]'")


def test_a_video_of_a_recording(recorded, tmp_path):
    _needs_video()
    _, path, _, _ = recorded
    out = tmp_path / "top.mp4"
    proc = run_cli("video", str(path), "--out", str(out), "--camera", "top", "--fps", "5", "--size", "160x96")
    assert proc.returncode == 0, proc.stderr
    rate, frames = _frames(out)
    assert rate == 5 and len(frames) == 16  # 3 s at 5 fps, both ends
    assert all(f.shape == (96, 160, 3) for f in frames)
    assert not all(np.array_equal(frames[0], f) for f in frames[1:])  # the robot moves
    assert f"wrote {out} (16 frames" in proc.stdout
    assert not list(tmp_path.glob(".top.mp4.*"))  # no temporary file left


def test_a_video_of_a_scenario_at_twice_the_speed(tmp_path):
    _needs_video()
    out = tmp_path / "chase.mp4"
    proc = run_cli("video", str(SCENARIO), "--out", str(out), "--fps", "4", "--speed", "2", "--duration", "4",
                   "--size", "128x72")
    assert proc.returncode == 0, proc.stderr
    rate, frames = _frames(out)
    assert rate == 4 and len(frames) == 9 and frames[0].shape == (72, 128, 3)  # 4 s at 2x: 2 s of video
    assert len({f.tobytes() for f in frames}) > 1


def test_bad_video_input(recorded, tmp_path):
    _, path, _, _ = recorded
    cut = tmp_path / "cut.rrd"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    assert_one_line_error(run_cli("video", str(cut), "--out", str(tmp_path / "v.mp4")), "cut.rrd", "incomplete")
    assert_one_line_error(run_cli("video", str(path), "--out", str(tmp_path / "v.mp4"), "--model", str(SCENARIO)),
                          "--model: only with a scenario")
    notes = tmp_path / "notes.rrd"
    notes.write_text("not a recording")
    assert_one_line_error(run_cli("video", str(notes), "--out", str(tmp_path / "v.mp4")), "notes.rrd")
    assert not (tmp_path / "v.mp4").exists()
