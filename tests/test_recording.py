"""Rerun recordings: contents read back, values, atomicity, viewer commands, snapshot, figures."""

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from conftest import assert_one_line_error, run_cli
from rerun.chunk import RrdReader

from twin.io.recording import write_identification_recording, write_tracking_recording
from twin.io.scenario import load_scenario
from twin.io.viewer import rerun_executable, vulkan_available
from twin.robot.sim import Twin
from twin.studies.tracking import run_tracking

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
#: Documented in docs/recording.md: a 120 s run records to about 6.6 MB.
MAX_BYTES_120_S = 10_000_000


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rec")
    twin = Twin.load(odometry_radii_m="calibrated")
    result = run_tracking(load_scenario(SCENARIOS / "paper_circle.yaml"), duration_s=20.0, twin=twin)
    paths = write_tracking_recording(result, folder / "paper_circle-test.rrd", twin.mj)
    return result, paths[0], folder


def scalars(path, entity):
    """(times [s], values) of a scalar entity, read back with RrdReader."""
    chunks = RrdReader(str(path)).stream().filter(content=entity, is_static=False).to_chunks()
    times, values = [], []
    for chunk in chunks:
        batch = chunk.to_record_batch()
        if "Scalars:scalars" not in batch.schema.names:
            continue
        times.append(batch.column("sim_time").cast(pa.int64()).to_numpy())
        values.append(np.array([v[0] for v in batch.column("Scalars:scalars").to_pylist()]))
    t, v = np.concatenate(times), np.concatenate(values)
    order = np.argsort(t, kind="stable")
    return t[order] / 1e9, v[order]


ENTITIES = ([f"/state/{p}/{k}" for p in ("reference", "twin", "reduced") for k in ("x", "y", "theta")]
            + [f"/errors/{p}/{k}" for p in ("twin", "reduced") for k in ("e_x", "e_y", "e_theta", "e_v", "e_omega")]
            + [f"/velocity/{p}/{k}" for p in ("command", "twin", "reduced") for k in ("v", "omega")]
            + [f"/drive/{s}/{k}" for s in ("left", "right") for k in ("voltage", "torque", "wheel_speed")]
            + [f"/sensors/odometry/{k}" for k in ("x", "y", "theta", "v", "omega")]
            + [f"/sensors/imu/{k}" for k in ("heading_rad", "yaw_rate_rad_s")])


def test_entities_present_with_one_sample_per_instant(recorded):
    result, path, _ = recorded
    for entity in ENTITIES:
        t, _ = scalars(path, entity)
        assert t.size == result.t.size, entity
        np.testing.assert_allclose(t, result.t, atol=1e-9)


def test_values_equal_the_in_memory_result(recorded):
    result, path, _ = recorded
    twin, reduced = result.plants["twin"], result.plants["reduced"]
    assert np.array_equal(scalars(path, "/state/twin/x")[1], twin.pose.x)
    assert np.array_equal(scalars(path, "/state/reduced/theta")[1], reduced.pose.theta)
    assert np.array_equal(scalars(path, "/errors/twin/e_theta")[1], twin.errors.e_theta_rad)
    assert np.array_equal(scalars(path, "/velocity/command/omega")[1], twin.command.omega)
    assert np.array_equal(scalars(path, "/drive/right/voltage")[1], twin.drive.voltage_right_V)


def test_every_sensor_is_recorded_as_it_reported(recorded):
    twin = recorded[0].plants["twin"]
    for name, trace in twin.sensors.items():
        for field, column in trace.signals.items():
            if field != "time_s":
                assert np.array_equal(scalars(recorded[1], f"/sensors/{name}/{field}")[1], column), (name, field)
    assert np.array_equal(twin.sensors["odometry"].signals.x, twin.odometry.x)


def test_static_text_and_robot_geometry(recorded):
    _, path, _ = recorded
    static = RrdReader(str(path)).stream().filter(is_static=True).to_chunks()
    entities = {c.entity_path for c in static}
    assert {"/info/scenario", "/info/delta", "/info/metrics", "/world/paths/reference"} <= entities
    assert any(e.startswith("/world/twin/base/") for e in entities)  # chassis, plates, casters ...
    assert any(e.startswith("/world/twin/wheel_left/") for e in entities)


def test_rrd_verify_passes(recorded):
    _, path, _ = recorded
    proc = subprocess.run([rerun_executable(), "rrd", "verify", str(path)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (path.parent / "paper_circle-latest.rrd").resolve() == path.resolve()


def test_a_killed_run_leaves_no_file_under_the_final_name(recorded, tmp_path):
    result, good, _ = recorded
    script = textwrap.dedent(f"""
        import os, signal
        import twin.io.recording as recording
        from twin.io.scenario import load_scenario
        from twin.studies.tracking import run_tracking
        calls = 0
        real = recording._series
        def dying(*args, **kwargs):
            global calls
            calls += 1
            real(*args, **kwargs)
            if calls == 10:
                os.kill(os.getpid(), signal.SIGKILL)
        recording._series = dying
        scenario = load_scenario({str(SCENARIOS / "paper_circle.yaml")!r})
        result = run_tracking(scenario, duration_s=5.0, record_bodies=False)
        recording.write_tracking_recording(result, {str(tmp_path / "killed.rrd")!r})
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == -9, proc.stderr
    assert not (tmp_path / "killed.rrd").exists()
    assert not (tmp_path / "paper_circle-latest.rrd").exists()
    leftovers = list(tmp_path.glob(".killed.rrd.*"))
    assert leftovers  # the partial file, under its temporary name
    partial = tmp_path / "partial.rrd"
    shutil.copyfile(leftovers[0], partial)
    assert_one_line_error(run_cli("snapshot", str(partial), "--out", str(tmp_path / "x.png")), "incomplete")


def test_truncated_recording_is_refused(recorded, tmp_path):
    _, good, _ = recorded
    cut = tmp_path / "cut.rrd"
    data = good.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    assert_one_line_error(run_cli("snapshot", str(cut), "--out", str(tmp_path / "x.png")), "cut.rrd", "incomplete")
    assert not (tmp_path / "x.png").exists()


def test_bad_recording_arguments(tmp_path):
    assert_one_line_error(run_cli("snapshot", str(tmp_path / "none.rrd"), "--out", str(tmp_path / "x.png")),
                          "none.rrd", "not found")
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    assert_one_line_error(run_cli("view", str(text)), "notes.txt", "not a Rerun recording")


def test_snapshot_without_a_vulkan_driver(recorded, tmp_path, monkeypatch):
    import twin.io.viewer as viewer
    from twin.errors import ConfigError

    _, path, _ = recorded
    monkeypatch.setattr(viewer, "vulkan_available", lambda: False)
    with pytest.raises(ConfigError, match="no Vulkan driver"):
        viewer.snapshot(path, tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_view_needs_a_display(recorded, monkeypatch):
    _, path, _ = recorded
    proc = subprocess.run(
        [sys.executable, "-m", "twin.cli", "view", str(path)],
        capture_output=True,
        text=True,
        env={k: v for k, v in __import__("os").environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")},
    )
    assert_one_line_error(proc, "no display")


def test_120_s_recording_size(tmp_path):
    twin = Twin.load(odometry_radii_m="calibrated")
    result = run_tracking(load_scenario(SCENARIOS / "paper_circle.yaml"), twin=twin)
    path = write_tracking_recording(result, tmp_path / "full.rrd", twin.mj, link_latest=False)[0]
    assert path.stat().st_size < MAX_BYTES_120_S


def test_identification_recording(tmp_path):
    from twin.studies.identification import identify_twin

    report = identify_twin(starts=1, duration_s=10.0)
    path = write_identification_recording(report, tmp_path / "id.rrd")[0]
    t, v = scalars(path, "/identification/fit/measured/v")
    assert np.array_equal(v, report.fit_record.v)
    t, v = scalars(path, "/identification/validation/predicted/omega")
    assert v.size == report.validation_record.n - 1


def test_figures(recorded, tmp_path):
    from twin.io.results import save_npz

    result, _, _ = recorded
    npz = save_npz(result, tmp_path / "run.npz")
    proc = run_cli("figures", str(npz), "--out", str(tmp_path / "fig"))
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    pngs = sorted((tmp_path / "fig").glob("*.png"))
    assert [p.name for p in pngs] == ["paper_circle-paths.png", "paper_circle-pose-errors.png",
                                      "paper_circle-velocity-errors.png"]
    for p in pngs:
        assert np.asarray(Image.open(p)).std() > 5


def test_figures_show_both_plants_and_the_settled_errors(recorded, tmp_path, monkeypatch):
    """The twin and the reduced model are drawn so that both show where they agree (solid and wide under dashed
    and narrow), the distance between them has its own panel, and each error has a zoom on the settled window
    whose scale is that of the table's settled maxima (milli-units), not the transient's."""
    from twin.io import figures
    from twin.io.results import save_npz

    result, _, _ = recorded
    npz = save_npz(result, tmp_path / "run.npz")
    shown = {}
    save = figures._save

    def keep(fig, target, plt, dpi=130):
        shown[target.name] = [(ax, ax.get_title()) for ax in fig.axes]
        for ax in fig.axes:  # read the limits before the figure is closed
            ax._kept_ylim = ax.get_ylim()
        return save(fig, target, plt, dpi)

    monkeypatch.setattr(figures, "_save", keep)
    figures.write_figures(npz, tmp_path / "fig")
    paths = shown["paper_circle-paths.png"]
    top = paths[0][0]
    styles = {line.get_label(): (line.get_linestyle(), line.get_linewidth()) for line in top.get_lines()}
    assert styles["twin"][0] == "-" and styles["reduced"][0] != "-" and styles["twin"][1] > styles["reduced"][1]
    assert any("twin - reduced" in title for _, title in paths)
    settled = result.t >= result.t[-1] / 2
    for name, keys in (("pose-errors", ("e_x_m", "e_y_m", "e_theta_rad")), ("velocity-errors", ("e_v_m_s",
                                                                                                "e_omega_rad_s"))):
        axes = [ax for ax, _ in shown[f"paper_circle-{name}.png"]]
        wholes, zooms = axes[0::2], axes[1::2]
        for key, whole, zoom in zip(keys, wholes, zooms, strict=True):
            top_settled = 1e3 * np.max(np.abs(result.plants["twin"].errors[key][settled]))
            lo, hi = zoom._kept_ylim
            assert top_settled <= max(abs(lo), abs(hi)) <= 3 * top_settled, (name, key)  # the zoom is the settled
            assert np.ptp(whole._kept_ylim) > 10 * np.ptp(zoom._kept_ylim) / 1e3, (name, key)  # the whole run's


def _headless_viewers() -> set[int]:
    """PIDs of running headless Rerun viewers (Linux /proc)."""
    pids = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmd = (entry / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if any(part.endswith(b"rerun") for part in cmd[:1]) and b"--headless" in cmd:
                pids.add(int(entry.name))
    return pids


@pytest.mark.skipif(not vulkan_available(), reason="no Vulkan driver (Debian: apt-get install mesa-vulkan-drivers); "
                                                    "CI installs it")
def test_snapshot_renders_the_expected_view(recorded, tmp_path):
    from PIL import Image

    _, path, _ = recorded
    out = tmp_path / "shot.png"
    before = _headless_viewers()
    proc = run_cli("snapshot", str(path), "--at", "15", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert _headless_viewers() <= before  # the viewer and its launcher are both gone
    image = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert image.shape[0] >= 800 and image.shape[1] >= 1400
    assert image.std() > 10  # not blank
    h, w, _ = image.shape

    def share(region, test):
        r, g, b = region[..., 0], region[..., 1], region[..., 2]
        return float(np.mean(test(r, g, b)))

    def blue(r, g, b):
        return (b > r + 80) & (b > g + 40)             # the reduced plant's path (60, 140, 255)
    def grey(r, g, b):
        return (np.abs(r - g) < 12) & (np.abs(g - b) < 12) & (r > 130)  # the reference
    def brown(r, g, b):
        return (r > b + 25) & (g > b + 10) & (r > g) & (r > 60)        # plates (0.45 0.35 0.25)
    top_view = image[int(0.06 * h):int(0.58 * h), int(0.38 * w):int(0.74 * w)]
    # thresholds at about half of what a 20 s run draws (measured 0.0035 blue, 0.0027 grey)
    assert share(top_view, blue) > 0.0015
    assert share(top_view, grey) > 0.0012
    robot_view = image[int(0.06 * h):int(0.58 * h), : int(0.37 * w)]
    assert share(robot_view, brown) > 0.001
    # and the pose-error plot (bottom left) has drawn lines, not just its frame
    plot = image[int(0.64 * h):int(0.94 * h), int(0.03 * w):int(0.33 * w)]
    assert share(plot, lambda r, g, b: (r > 150) & (g > 80) & (b < 80)) > 0.001  # the twin's orange series
