"""Rerun recordings (.rrd) of tracking and identification runs, for viewer playback.

Logging consumes a run's result objects after the run; nothing here is called
from the controllers, the twin or the identifier. Whole arrays go through
``RecordingStream.send_columns``. Each file is written under a temporary name
and renamed only after the stream is closed (which writes the footer), so a
crash or a kill never leaves a complete-looking file under the final name.

Entity paths (scripts can rely on them):

- ``state/{reference,twin,reduced}/{x,y,theta}``
- ``errors/{twin,reduced}/{e_x,e_y,e_theta,e_v,e_omega}``
- ``velocity/{reference,command,twin,reduced}/{v,omega}`` (``command`` is what
  the twin was sent; ``command_reduced`` what the reduced plant was sent)
- ``drive/{left,right}/{voltage,torque,wheel_speed}``
- ``world/...`` the 3D scene (robot geometry from the compiled MJCF, paths),
  ``top_view/...`` the top-down paths (2D, y flipped: Rerun's 2D y points down)
- ``world/scene/...`` the world's fixed geoms, ``world/scan`` each new scan's hits in the world,
  ``world/events/<sensor>`` and ``events/<sensor>`` (a text log) each bumper, cliff and wheel-drop change
- ``info/{scenario,delta,metrics}`` static markdown
- identification: ``identification/{fit,validation}/{measured,predicted,command}/{v,omega}``

Quaternions: MuJoCo stores wxyz, Rerun wants xyzw; converted here.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import yaml

from twin.control.metrics import ERROR_KEYS, PAPER_LABORATORY, PAPER_SIMULATION, format_navigation, window_legend
from twin.io.atomic import atomic_path
from twin.robot.build import OUTLINE, WHEELS, load_twin

APP_ID = "twin"
TIMELINE = "sim_time"
COLORS = {"reference": [200, 200, 200], "twin": [255, 140, 0], "reduced": [60, 140, 255], "odometry": [60, 200, 90],
          "command": [220, 60, 200], "command_reduced": [120, 120, 255]}
UNITS = {"x": "m", "y": "m", "theta": "rad", "v": "m/s", "omega": "rad/s", "e_x": "m", "e_y": "m",
         "e_theta": "rad", "e_v": "m/s", "e_omega": "rad/s", "voltage": "V", "torque": "N m",
         "wheel_speed": "rad/s"}


#: Entity names of the errors (``errors/<plant>/<key>``) and the signals they come from.
ERROR_PATHS = {"e_x": "e_x_m", "e_y": "e_y_m", "e_theta": "e_theta_rad", "e_v": "e_v_m_s", "e_omega": "e_omega_rad_s"}


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


# ------------------------------------------------------------------ blueprint
def _history():
    """Show everything up to the time cursor: the paths grow as the run plays."""
    return rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                                end=rrb.TimeRangeBoundary.cursor_relative(seconds=0.0))


#: Legends where the curves are not (looked at in a snapshot of paper_circle): the errors start with a
#: transient and settle at zero, near the top of their plots, so their legends go bottom right, clear
#: of both; velocities settle near the bottom (top right is free); the pose's theta grows to the top
#: right (top left is free). The default top-right legend sat on the settled error curves.
_Corner = rrb.components.Corner2D
_LEGEND = rrb.PlotLegend(corner=_Corner.RightBottom, visible=True)
_LEGEND_TOP_RIGHT = rrb.PlotLegend(corner=_Corner.RightTop, visible=True)
_LEGEND_TOP_LEFT = rrb.PlotLegend(corner=_Corner.LeftTop, visible=True)


def tracking_blueprint() -> rrb.Blueprint:
    """Laid out like the paper's Figs. 5-6 and 8-9: the robot, the paths, pose errors, velocities."""
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial3DView(name="Robot (3D)", origin="world", time_ranges=_history()),
                rrb.Spatial2DView(name="Paths (top view)", origin="top_view", time_ranges=_history()),
                rrb.Tabs(
                    rrb.TextDocumentView(name="Metrics", origin="info/metrics"),
                    rrb.TextDocumentView(name="Delta", origin="info/delta"),
                    rrb.TextDocumentView(name="Scenario", origin="info/scenario"),
                    rrb.TextLogView(name="Events", origin="events"),
                ),
                column_shares=[3, 3, 2],
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(
                    name="Pose errors (Fig. 6a)",
                    origin="/",
                    plot_legend=_LEGEND,
                    contents=[f"/errors/{p}/{k}" for p in ("twin", "reduced") for k in ("e_x", "e_y", "e_theta")],
                ),
                rrb.TimeSeriesView(
                    name="Velocity errors (Fig. 6b)",
                    origin="/",
                    plot_legend=_LEGEND,
                    contents=[f"/errors/{p}/{k}" for p in ("twin", "reduced") for k in ("e_v", "e_omega")],
                ),
                rrb.Tabs(
                    rrb.TimeSeriesView(name="Velocities", origin="velocity", plot_legend=_LEGEND_TOP_RIGHT),
                    rrb.TimeSeriesView(name="Pose", origin="state", plot_legend=_LEGEND_TOP_LEFT),
                    rrb.TimeSeriesView(name="Drive", origin="drive", plot_legend=_LEGEND_TOP_RIGHT),
                ),
            ),
            row_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def _fit_views(stage: str, title: str) -> list[rrb.TimeSeriesView]:
    """Command, measurement and prediction of each channel of one identification stage, a view each."""
    series = ("command", "measured", "predicted")
    return [rrb.TimeSeriesView(name=f"{title}: {k}", origin="/", plot_legend=_LEGEND,
                               contents=[f"/identification/{stage}/{s}/{k}" for s in series])
            for k in ("v", "omega")]


def identification_blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(*_fit_views("fit", "Fit")),
            rrb.Horizontal(
                *_fit_views("validation", "Held out"),
                rrb.TextDocumentView(name="Identification", origin="info/identification"),
            ),
        ),
        collapse_panels=True,
    )


# ------------------------------------------------------------------ helpers
def _series(rec: rr.RecordingStream, path: str, t: np.ndarray, values: np.ndarray, name: str, color) -> None:
    rec.log(path, rr.SeriesLines(names=[name], colors=[color]), static=True)
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                     columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def _geom_archetype(mj: mujoco.MjModel, g: int):
    size = mj.geom_size[g]
    color = (np.clip(mj.geom_rgba[g], 0, 1) * 255).astype(np.uint8)
    kind = mj.geom_type[g]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[color], fill_mode="solid")
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[color], fill_mode="solid")
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[color], fill_mode="solid")
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=[color], fill_mode="solid")
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], colors=[color])
    return None


def _log_geom(rec: rr.RecordingStream, mj: mujoco.MjModel, g: int, path: str) -> bool:
    """Geom ``g``'s shape at ``path``, static, in its body's frame; False for a shape Rerun is not given."""
    archetype = _geom_archetype(mj, g)
    if archetype is None:
        return False
    rec.log(path, rr.Transform3D(translation=mj.geom_pos[g], quaternion=wxyz_to_xyzw(mj.geom_quat[g])), static=True)
    rec.log(path, archetype, static=True)
    return True


def log_robot_geometry(rec: rr.RecordingStream, mj: mujoco.MjModel, root: str = "world/twin") -> dict[str, str]:
    """Static geometry of every robot geom, under its body's entity. Returns body name -> entity path.

    The wheels' collision spheres and the body's outline are left out: the wheels' visual cylinders and the
    bumper show them.
    """
    paths = {}
    for b in range(1, mj.nbody):
        name = mj.body(b).name or f"body{b}"
        paths[name] = f"{root}/{name}"
    for g in range(mj.ngeom):
        b = int(mj.geom_bodyid[g])
        name = mj.geom(g).name or f"geom{g}"
        if b == 0 or name in WHEELS or name == OUTLINE:
            continue
        _log_geom(rec, mj, g, f"{paths[mj.body(b).name or f'body{b}']}/{name}")
    return paths


def log_world_geometry(rec: rr.RecordingStream, mj: mujoco.MjModel, root: str = "world/scene") -> int:
    """Static geometry of the world's fixed geoms (the walls, tables, sills of a scenario's world; planes, the
    floors, are left out: Rerun's grid stands for them). Returns how many geoms were logged."""
    count = 0
    for g in range(mj.ngeom):
        if int(mj.geom_bodyid[g]) != 0 or mj.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        count += _log_geom(rec, mj, g, f"{root}/{mj.geom(g).name or f'geom{g}'}")
    return count


def _rotations(quat_wxyz: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices of (n, 4) unit quaternions w, x, y, z."""
    w, x, y, z = (np.asarray(quat_wxyz, dtype=float)[:, i] for i in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)], axis=-2)


def scan_points_in_world(result, trace) -> tuple[np.ndarray, list[np.ndarray]]:
    """Each new scan's hits as world points, through the base's ground-truth pose at the tick it was read and
    the scan's frame on the robot (the run's /tf_static). Returns the ticks of the new scans and their points.
    The robot's pose is the tick's; the scan was cast at its stamp, at most a control period earlier."""
    geometry = trace.info
    frame = next(f for f in result.frames if f.child == geometry.frame)
    base = result.body_poses["base"]
    stamps = trace.signals["stamp_s"]
    new = np.flatnonzero(np.r_[True, np.diff(stamps) != 0.0])
    angles = geometry.angle_min_rad + geometry.angle_increment_rad * np.arange(geometry.rays)
    ray_dirs = np.column_stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)])
    site_rot = _rotations(np.array([frame.quat_wxyz]))[0]
    site_pos = np.array(frame.xyz_m)
    base_rot = _rotations(np.column_stack([base.qw, base.qx, base.qy, base.qz]))
    base_pos = np.column_stack([base.x, base.y, base.z])
    ranges = trace.arrays["ranges_m"]
    points = []
    for k in new.tolist():
        hit = np.isfinite(ranges[k])
        in_base = site_pos + (ranges[k][hit, None] * ray_dirs[hit]) @ site_rot.T
        points.append(base_pos[k] + in_base @ base_rot[k].T)
    return new, points


#: The switch sensors' events as the recording marks them: the sensor, its switches, what "on" is called.
EVENT_SENSORS = {"bumpers": (("left", "centre", "right"), "pressed"), "cliffs": (("left", "centre", "right"), "cliff"),
                 "wheel_drops": (("left", "right"), "dropped")}


def _log_sensors_in_world(rec: rr.RecordingStream, result) -> None:
    """The scan as points in the world, and each switch event as a line of the event log and a marker in the 3-D
    view where the robot was (``events/<sensor>``, ``world/events/<sensor>``)."""
    twin = result.plants["twin"]
    t = result.t
    scan = twin.sensors.get("scan")
    if scan is not None and "base" in result.body_poses:
        ticks, points = scan_points_in_world(result, scan)
        rec.log("world/scan", rr.Points3D.from_fields(colors=[[255, 40, 40]], radii=[0.01]), static=True)
        if ticks.size:
            rec.send_columns("world/scan", indexes=[rr.TimeColumn(TIMELINE, duration=t[ticks])],
                             columns=rr.Points3D.columns(positions=np.concatenate(points)).partition(
                                 [len(p) for p in points]))
    pose = twin.pose
    for name, (sides, word) in EVENT_SENSORS.items():
        trace = twin.sensors.get(name)
        if trace is None:
            continue
        on = np.column_stack([trace.signals[side] for side in sides]) > 0.5
        changed = np.flatnonzero(np.any(on[1:] != on[:-1], axis=1)) + 1
        for k in changed.tolist():
            now = [side for side, flag in zip(sides, on[k].tolist(), strict=True) if flag]
            rec.set_time(TIMELINE, duration=float(t[k]))
            text = f"{name}: {', '.join(now)} {word}" if now else f"{name}: all released"
            rec.log(f"events/{name}", rr.TextLog(text, level="WARN" if now else "INFO"))
            if now:  # a marker above the robot while a switch is on
                rec.log(f"world/events/{name}", rr.Points3D([[pose.x[k], pose.y[k], 0.45]], radii=[0.04],
                                                            colors=[[255, 220, 0]], labels=[text]))
            else:
                rec.log(f"world/events/{name}", rr.Clear(recursive=False))
        rec.reset_time()


@contextlib.contextmanager
def recording_stream(path: Path, blueprint: rrb.Blueprint, recording_id: str | None = None):
    """A RecordingStream saving to a temporary name beside ``path``; renamed onto it only after
    ``disconnect()`` has written the footer, so a kill never leaves a complete-looking file."""
    with atomic_path(path, suffix=".rrd.part") as tmp:
        rec = rr.RecordingStream(APP_ID, recording_id=recording_id or str(uuid.uuid4()))
        rec.save(str(tmp), default_blueprint=blueprint)
        yield rec
        rec.flush()
        rec.disconnect()


def _link_latest(final: Path, latest: Path) -> Path:
    """<name>-latest.rrd: a relative symlink, replaced atomically (a copy where links are not allowed)."""
    tmp = latest.with_name(f".{latest.name}.{os.getpid()}.link")
    try:
        if tmp.exists() or tmp.is_symlink():
            tmp.unlink()
        os.symlink(final.name, tmp)
        os.replace(tmp, latest)
    except OSError:
        import shutil

        with atomic_path(latest, suffix=".rrd.part") as part:
            shutil.copyfile(final, part)
    return latest


# ------------------------------------------------------------------ tracking
def _metrics_markdown(result) -> str:
    """Both plants beside the paper, as a markdown table (narrow enough for the viewer's panel)."""
    res = result.results_dict()
    head = ["", "twin, from t_reg", "reduced, from t_reg", "twin, settled", "paper sim.", "paper lab."]
    rows = []
    for key in ERROR_KEYS:
        rows.append(
            [
                f"max \\|{key}\\|",
                f"{res['twin']['max_abs'][key]:.4g}",
                f"{res['reduced']['max_abs'][key]:.4g}",
                f"{res['twin']['settled']['max_abs'][key]:.4g}",
                f"{PAPER_SIMULATION[key]:g}",
                f"{PAPER_LABORATORY[key]:g}",
            ]
        )
    reg = [res[p]["regulation_time_s"] for p in ("twin", "reduced")]
    rows.append(["regulation time [s]", *("never" if r is None else f"{r:.2f}" for r in reg), "",
                 f"{PAPER_SIMULATION['regulation_time_s']:g}", f"{PAPER_LABORATORY['regulation_time_s']:g}"])
    rows.append(
        [
            "mean \\|e_xy\\| [m]",
            f"{res['twin']['mean_position_error_m']:.4g}",
            f"{res['reduced']['mean_position_error_m']:.4g}",
            "",
            "",
            f"{PAPER_LABORATORY['mean_position_error_m']:g}",
        ]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    navigation = res["twin"].get("navigation")
    world = ""
    if navigation is not None:
        world = "\n## In the world (the twin)\n\n```\n" + format_navigation(navigation) + "\n```\n"
    if result.scenario.controller.behaviour == "random_walker":
        return (f"# {result.scenario.name}\n\nA random walker tracks no path: its errors against the scenario's "
                f"trajectory say nothing.\n{world}")
    legend = window_legend(float(result.t[-1]), res["twin"]["regulation_band_m"], res["twin"]["regulation_band_rad"])
    return (f"# {result.scenario.name}\n\nMaximum errors against ground truth (units m, rad, m/s, rad/s).\n\n"
            + "\n".join(lines) + "\n\n```\n" + "\n".join(legend) + "\n```\n" + world)


def write_tracking_recording(result, path: str | Path, mj: mujoco.MjModel | None = None,
                             link_latest: bool = True) -> list[Path]:
    """Write the .rrd of a tracking run (and, by default, <scenario>-latest.rrd beside it)."""
    path = Path(path)
    if mj is None:
        mj = load_twin(result.scenario.model, world=result.scenario.world).mj
    t = result.t
    with recording_stream(path, tracking_blueprint()) as rec:
        idx = [rr.TimeColumn(TIMELINE, duration=t)]
        # --- static text
        rec.log(
            "info/scenario",
            rr.TextDocument(
                "# Scenario\n\n```yaml\n" + yaml.safe_dump(result.scenario.raw, sort_keys=False) + "```\n",
                media_type=rr.MediaType.MARKDOWN,
            ),
            static=True,
        )
        d, a = result.delta_used, result.delta_analytic
        rows = "\n".join(
            f"| {k} | {getattr(d, k):.6g} | {getattr(a, k):.6g} |" for k in ("delta1", "delta2", "delta3", "delta4")
        )
        rec.log(
            "info/delta",
            rr.TextDocument(
                f"# Delta\n\nsource: **{result.delta_source}**\n\n| | used | analytic |\n|---|---|---|\n{rows}\n",
                media_type=rr.MediaType.MARKDOWN,
            ),
            static=True,
        )
        rec.log(
            "info/metrics", rr.TextDocument(_metrics_markdown(result), media_type=rr.MediaType.MARKDOWN), static=True
        )
        # --- 3D scene
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        ref = result.reference
        # A random walker tracks no path: the reference and the reduced plant (which has no world to bump
        # into, and drives through its walls) would only mislead in its pictures; its series stay.
        tracks = result.scenario.controller.behaviour == "track"
        if tracks:
            rec.log("world/paths/reference", rr.LineStrips3D([np.column_stack([ref.x, ref.y, np.zeros(t.size)])],
                                                             colors=[COLORS["reference"]], radii=[0.004]), static=True)
            rec.log("top_view/reference", rr.LineStrips2D([np.column_stack([ref.x, -ref.y])],
                                                          colors=[COLORS["reference"]], radii=[0.004]), static=True)
        paths = log_robot_geometry(rec, mj)
        log_world_geometry(rec, mj)
        for body, poses in result.body_poses.items():
            if body in paths:
                rec.send_columns(paths[body], indexes=idx,
                                 columns=rr.Transform3D.columns(
                                     translation=np.column_stack([poses.x, poses.y, poses.z]),
                                     quaternion=np.column_stack([poses.qx, poses.qy, poses.qz, poses.qw])))
        red = result.plants["reduced"].pose
        traces = {"twin": result.plants["twin"].pose}
        if tracks:  # the reduced plant as a translucent disc at its pose
            rec.log("world/reduced/robot", rr.Cylinders3D(lengths=[0.02], radii=[0.178], centers=[[0, 0, 0.06]],
                                                          colors=[COLORS["reduced"] + [120]]), static=True)
            half = red.theta / 2
            quat = np.column_stack([np.zeros(t.size), np.zeros(t.size), np.sin(half), np.cos(half)])
            rec.send_columns("world/reduced/robot", indexes=idx, columns=rr.Transform3D.columns(
                translation=np.column_stack([red.x, red.y, np.zeros(t.size)]), quaternion=quat))
            traces["reduced"] = red
        if result.scenario.controller.pose_source == "odometry":
            traces["odometry"] = result.plants["twin"].measured_pose
        for name, pose in traces.items():
            rec.log(f"world/paths/{name}", rr.Points3D.from_fields(colors=[COLORS[name]], radii=[0.006]), static=True)
            rec.send_columns(
                f"world/paths/{name}",
                indexes=idx,
                columns=rr.Points3D.columns(
                    positions=np.column_stack([pose.x, pose.y, np.full(t.size, 0.002)])
                ),
            )
            rec.log(f"top_view/{name}", rr.Points2D.from_fields(colors=[COLORS[name]], radii=[0.006]), static=True)
            rec.send_columns(f"top_view/{name}", indexes=idx,
                             columns=rr.Points2D.columns(positions=np.column_stack([pose.x, -pose.y])))
        # --- time series
        for key in ("x", "y", "theta"):
            _series(rec, f"state/reference/{key}", t, ref[key], f"reference {key} [{UNITS[key]}]", COLORS["reference"])
            for plant in ("twin", "reduced"):
                _series(
                    rec,
                    f"state/{plant}/{key}",
                    t,
                    result.plants[plant].pose[key],
                    f"{plant} {key} [{UNITS[key]}]",
                    COLORS[plant],
                )
        for plant in ("twin", "reduced"):
            errors = result.plants[plant].errors
            for key, signal in ERROR_PATHS.items():
                _series(rec, f"errors/{plant}/{key}", t, errors[signal], f"{plant} {key} [{UNITS[key]}]", COLORS[plant])
        for key in ("v", "omega"):
            _series(
                rec,
                f"velocity/reference/{key}",
                t,
                ref[key],
                f"reference {key} [{UNITS[key]}]",
                COLORS["reference"],
            )
            _series(rec, f"velocity/command/{key}", t, result.plants["twin"].command[key],
                    f"command to twin {key} [{UNITS[key]}]", COLORS["command"])
            _series(rec, f"velocity/command_reduced/{key}", t, result.plants["reduced"].command[key],
                    f"command to reduced {key} [{UNITS[key]}]", COLORS["command_reduced"])
            for plant in ("twin", "reduced"):
                _series(rec, f"velocity/{plant}/{key}", t, result.plants[plant].velocity[key],
                        f"{plant} {key} [{UNITS[key]}]", COLORS[plant])
        _drive_and_sensor_series(rec, t, result.plants["twin"])
        _log_sensors_in_world(rec, result)
    out = [path]
    if link_latest:
        out.append(_link_latest(path, path.with_name(f"{result.scenario.name}-latest.rrd")))
    return out


def _drive_and_sensor_series(rec: rr.RecordingStream, t: np.ndarray, twin) -> None:
    """The twin's wheel telemetry, and every field of every sensor's reports as ``sensors/<name>/<field>``."""
    drive = twin.drive
    if drive is not None:
        for side in ("left", "right"):
            for key, unit in (("voltage", "V"), ("torque", "N_m"), ("wheel_speed", "rad_s")):
                color = COLORS["twin"] if side == "left" else COLORS["reduced"]
                _series(rec, f"drive/{side}/{key}", t, drive[f"{key}_{side}_{unit}"],
                        f"{side} {key} [{UNITS[key]}]", color)
    for name, trace in twin.sensors.items():
        for field, column in trace.signals.items():
            if field != "time_s":  # the timeline already
                _series(rec, f"sensors/{name}/{field}", t, column, f"{name} {field}", COLORS["odometry"])


# ------------------------------------------------------------- identification
def write_identification_recording(report, path: str | Path, name: str = "identify",
                                   link_latest: bool = True) -> list[Path]:
    path = Path(path)
    with recording_stream(path, identification_blueprint()) as rec:
        text = ("# Identification\n\n```\n" + report.tables() + "\n```\n\n"
                + "source: `" + yaml.safe_dump(report.source, default_flow_style=True).strip() + "`\n")
        rec.log("info/identification", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
        for part, channels in report.series().items():
            for key, series in channels.items():
                unit = UNITS[key]
                for kind, color in (("measured", COLORS["twin"]), ("command", COLORS["command"]),
                                    ("predicted", COLORS["reduced"])):
                    t, values = series[kind]
                    _series(rec, f"identification/{part}/{kind}/{key}", t, values, f"{kind} {key} [{unit}]", color)
    out = [path]
    if link_latest:
        out.append(_link_latest(path, path.with_name(f"{name}-latest.rrd")))
    return out


def write_series_recording(series: dict[str, tuple[np.ndarray, np.ndarray]], path: Path, title: str = "") -> list[Path]:
    """Named time series (entity path -> (t [s], values)) as a recording of time-series plots, atomically."""
    blueprint = rrb.Blueprint(rrb.Vertical(
        rrb.TimeSeriesView(name="Pose", origin="state", plot_legend=_LEGEND_TOP_LEFT),
        rrb.TimeSeriesView(name="Velocities", origin="velocity", plot_legend=_LEGEND_TOP_RIGHT)), collapse_panels=True)
    with recording_stream(path, blueprint) as rec:
        if title:
            rec.log("info/title", rr.TextDocument(f"# {title}", media_type=rr.MediaType.MARKDOWN), static=True)
        for entity, (t, values) in series.items():
            name = entity.split("/", 1)[1].replace("/", " ")
            _series(rec, entity, np.asarray(t, float), np.asarray(values, float), name, COLORS["twin"])
    return [path]


def write_calibration_recording(series: dict[str, tuple[np.ndarray, np.ndarray]], costs, path: Path,
                                title: str = "") -> list[Path]:
    """``twin calibrate``'s recording: the log's odometry, the nominal and the calibrated twin on the same
    velocity plots (entity paths velocity/<who>/<v|omega>), and the cost at each evaluation of the fit (on an
    ``evaluation`` timeline of its own), atomically."""
    blueprint = rrb.Blueprint(rrb.Vertical(
        rrb.TimeSeriesView(name="v [m/s]", origin="velocity", contents=["+ velocity/*/v"],
                           plot_legend=_LEGEND_TOP_RIGHT),
        rrb.TimeSeriesView(name="omega [rad/s]", origin="velocity", contents=["+ velocity/*/omega"],
                           plot_legend=_LEGEND_TOP_RIGHT),
        rrb.TimeSeriesView(name="cost per evaluation", origin="calibration", plot_legend=_LEGEND_TOP_RIGHT)),
        collapse_panels=True)
    palette = {"log": COLORS["odometry"], "nominal": COLORS["reference"], "calibrated": COLORS["twin"]}
    with recording_stream(path, blueprint) as rec:
        if title:
            rec.log("info/title", rr.TextDocument(f"# {title}", media_type=rr.MediaType.MARKDOWN), static=True)
        for entity, (t, values) in series.items():
            who = entity.split("/")[1]
            values = np.asarray(values, float)
            keep = np.isfinite(values)
            _series(rec, entity, np.asarray(t, float)[keep], values[keep], who, palette.get(who, COLORS["twin"]))
        rec.log("calibration/cost", rr.SeriesLines(names=["0.5 |r|^2"], colors=[COLORS["twin"]]), static=True)
        rec.send_columns("calibration/cost", indexes=[rr.TimeColumn("evaluation", sequence=np.arange(len(costs)))],
                         columns=rr.Scalars.columns(scalars=np.asarray(costs, dtype=float)))
    return [path]
