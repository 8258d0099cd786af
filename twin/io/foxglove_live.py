"""A run served live to Foxglove (``twin run SCENARIO --foxglove [PORT]``), with Foxglove's own SDK.

``foxglove-sdk`` (the ``foxglove`` extra) serves Foxglove's WebSocket protocol; the Foxglove app (or any client of
the protocol) connects to ``ws://127.0.0.1:PORT``. Channels, all stamped in simulated time (the server also
broadcasts it, so the app's clock is the run's):

- ``/tf`` (foxglove.FrameTransforms): ``world`` -> ``base_footprint`` (the twin's ground-truth pose) and the
  robot's fixed frames (``base_footprint`` -> ``base_link`` -> each sensor's site, what a bag's /tf_static holds),
  sent at every tick so that a client that joins late has them;
- ``/pose``, ``/reduced/pose``, ``/reference/pose`` (foxglove.PoseInFrame, frame ``world``): the twin, the reduced
  plant and the reference now;
- ``/paths`` (foxglove.SceneUpdate): the reference path (grey) and the paths driven so far by the twin (orange) and
  the reduced plant (blue), each sent whole every ``path_period_s`` of simulated time;
- ``/errors`` (JSON): the tracking errors of each plant against ground truth, as the run's errors
  (``e_x_m``, ``e_y_m``, ``e_theta_rad``, ``e_v_m_s``, ``e_omega_rad_s``), for a Plot panel (``/errors.twin.e_x_m``);
- ``/scan`` (foxglove.LaserScan, in the laser's frame) at each new scan, when the scenario has a laser;
- ``/events`` (foxglove.Log) at each bumper, cliff and wheel-drop change, when it has those sensors, worded as the
  Rerun recording's event log.

The watcher only reads the run's rows (twin.studies.tracking.LiveRun), so a served run's results are those of one
that is not served. The server binds 127.0.0.1 only.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from twin.control.loop import ERRORS
from twin.control.metrics import tracking_errors
from twin.errors import ParameterError
from twin.io.recording import EVENT_SENSORS

DEFAULT_PORT = 8765
#: Colours (RGBA, 0..1) as in the Rerun recording.
COLORS = {"reference": (0.78, 0.78, 0.78, 1.0), "twin": (1.0, 0.55, 0.0, 1.0), "reduced": (0.24, 0.55, 1.0, 1.0)}
#: The most points a path is sent with.
MAX_PATH_POINTS = 2000
WORLD = "world"
ERRORS_SCHEMA = {"type": "object", "properties": {
    "t_s": {"type": "number"},
    **{plant: {"type": "object", "properties": {key: {"type": "number"} for key in ERRORS}}
       for plant in ("twin", "reduced")}}}


def _sdk():
    try:
        import foxglove
    except ImportError:
        raise ParameterError("foxglove", "serving a run to Foxglove needs the foxglove extra: "
                                         "pip install -e '.[foxglove]' (the foxglove-sdk package)") from None
    return foxglove


def _stamp(m, t_s: float):
    ns = int(round(t_s * 1e9))
    return m.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _quat_z(m, theta: float):
    return m.Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))


def _planar_pose(m, x: float, y: float, theta: float):
    return m.Pose(position=m.Vector3(x=x, y=y, z=0.0), orientation=_quat_z(m, theta))


def _listener(needed: int):
    """A foxglove ServerListener (its other callbacks its defaults) whose ``event`` is set once clients have
    subscribed ``needed`` times (to any channels)."""
    from foxglove.websocket import ServerListener

    class Subscribed(ServerListener):
        def __init__(self):
            self.event, self.count, self._lock = threading.Event(), 0, threading.Lock()

        def on_subscribe(self, client, channel) -> None:
            with self._lock:
                self.count += 1
                if self.count >= needed:
                    self.event.set()

    return Subscribed()


class FoxgloveLive:
    """A watcher (twin.studies.tracking.Watcher) that serves the run on a Foxglove WebSocket server.

    :meth:`serve` starts the server (before the run, so that a port in use is refused before anything runs);
    :meth:`start` advertises the channels and, with ``wait_for_subscriptions`` (1: a client, the Foxglove app
    once a panel shows a topic), holds the run until clients have subscribed that many times."""

    def __init__(self, port: int = DEFAULT_PORT, *, wait_for_subscriptions: int = 0, path_period_s: float = 0.2,
                 message_backlog_size: int | None = None):
        self.port = port
        self.wait_for_subscriptions = wait_for_subscriptions
        self.path_period_s = path_period_s
        self.message_backlog_size = message_backlog_size
        self.server = None
        self.url = ""
        """The server's ws:// address, once it serves."""
        self.messages = 0
        """How many messages were logged (whether or not a client was there to take them)."""

    def serve(self) -> str:
        """Start the server; returns its ws:// address (``port`` 0: a free port, which the address names)."""
        fox = _sdk()
        from foxglove.websocket import Capability

        self._fox = fox
        self._context = fox.Context()
        self._listener = _listener(self.wait_for_subscriptions)
        try:
            self.server = fox.start_server(name="twin", host="127.0.0.1", port=self.port, context=self._context,
                                           capabilities=[Capability.Time], server_listener=self._listener,
                                           message_backlog_size=self.message_backlog_size)
        except RuntimeError as exc:
            raise ParameterError("foxglove", f"cannot serve on 127.0.0.1:{self.port} ({str(exc).strip()})") from None
        self.url = f"ws://127.0.0.1:{self.server.port}"
        return self.url

    def app_url(self) -> str:
        return self.server.app_url()

    def start(self, run) -> None:
        if self.server is None:
            self.serve()
        import foxglove.channels as ch
        import foxglove.messages as m

        self._m, ctx, twin = m, self._context, run.twin
        self._run = run
        self._plants = list(run.plants)
        self._tf = ch.FrameTransformsChannel("/tf", context=ctx)
        self._poses = {name: ch.PoseInFrameChannel("/pose" if name == "twin" else f"/{name}/pose", context=ctx)
                       for name in (*self._plants, "reference")}
        self._paths = ch.SceneUpdateChannel("/paths", context=ctx)
        self._errors = self._fox.Channel("/errors", schema=ERRORS_SCHEMA, context=ctx)
        self._scan = ch.LaserScanChannel("/scan", context=ctx) if "scan" in twin.sensors else None
        self._events = [name for name in EVENT_SENSORS if name in twin.sensors]
        self._log = ch.LogChannel("/events", context=ctx) if self._events else None
        frames = twin.physics.static_frames()
        self._footprint = frames[0].parent if frames else "base_footprint"
        self._static = [m.FrameTransform(parent_frame_id=f.parent, child_frame_id=f.child,
                                         translation=m.Vector3(x=f.xyz_m[0], y=f.xyz_m[1], z=f.xyz_m[2]),
                                         rotation=m.Quaternion(w=f.quat_wxyz[0], x=f.quat_wxyz[1], y=f.quat_wxyz[2],
                                                               z=f.quat_wxyz[3]))
                        for f in frames]
        refs = run.references
        self._reference_rows = np.array([(r.x, r.y, r.theta, r.v, r.omega) for r in refs])
        self._tracks = run.scenario.controller.behaviour == "track"
        step = max(1, math.ceil(len(refs) / MAX_PATH_POINTS))
        self._reference_path = [m.Point3(x=r.x, y=r.y, z=0.0) for r in refs[::step]]
        self._trail_every = max(1, math.ceil(len(refs) / MAX_PATH_POINTS))
        self._trails: dict[str, list] = {name: [] for name in self._plants}
        self._path_every = max(1, round(self.path_period_s / run.period_s))
        self._previous: dict[str, object] = {}
        self._last_scan = None
        if self.wait_for_subscriptions > 0:
            self._listener.event.wait()

    # ---------------------------------------------------------------- each tick
    def tick(self, k: int, t_s: float) -> None:
        m, ns = self._m, int(round(t_s * 1e9))
        stamp = _stamp(m, t_s)
        self.server.broadcast_time(ns)
        rows = {name: self._run.logger.latest(name) for name in self._plants}
        x, y, theta = rows["twin"]["pose"]
        ground = m.FrameTransform(timestamp=stamp, parent_frame_id=WORLD, child_frame_id=self._footprint,
                                  translation=m.Vector3(x=x, y=y, z=0.0), rotation=_quat_z(m, theta))
        self._tf.log(m.FrameTransforms(transforms=[ground, *self._static]), log_time=ns)
        ref = self._reference_rows[k]
        poses = {name: row["pose"] for name, row in rows.items()} | {"reference": tuple(ref[:3])}
        for name, pose in poses.items():
            self._poses[name].log(m.PoseInFrame(timestamp=stamp, frame_id=WORLD, pose=_planar_pose(m, *pose)),
                                  log_time=ns)
        doc = {"t_s": t_s}
        for name, row in rows.items():
            errors = tracking_errors(ref[None, :], np.array([row["pose"]]), np.array([row["velocity"]]))[0]
            doc[name] = dict(zip(ERRORS, errors.tolist(), strict=True))
        self._errors.log(doc, log_time=ns)
        self.messages += 2 + len(poses)
        for name, row in rows.items():
            if k % self._trail_every == 0:
                self._trails[name].append(m.Point3(x=row["pose"][0], y=row["pose"][1], z=0.0))
        if k % self._path_every == 0 or k == len(self._reference_rows) - 1:
            self._send_paths(stamp, ns, rows)
        self._sensors(stamp, ns)

    def _line(self, stamp, name: str, points: list):
        m = self._m
        r, g, b, a = COLORS[name]
        return m.SceneEntity(timestamp=stamp, frame_id=WORLD, id=f"{name}_path", lines=[m.LinePrimitive(
            type=m.LinePrimitiveLineType.LineStrip, thickness=0.01, scale_invariant=False, points=points,
            color=m.Color(r=r, g=g, b=b, a=a))])

    def _send_paths(self, stamp, ns: int, rows) -> None:
        m = self._m
        entities = [self._line(stamp, "reference", self._reference_path)] if self._tracks else []
        for name, row in rows.items():  # the trail up to now, the current point last
            now = m.Point3(x=row["pose"][0], y=row["pose"][1], z=0.0)
            entities.append(self._line(stamp, name, [*self._trails[name], now]))
        self._paths.log(m.SceneUpdate(entities=entities), log_time=ns)
        self.messages += 1

    def _sensors(self, stamp, ns: int) -> None:
        m, rows = self._m, self._run.sensor_rows
        if self._scan is not None and rows.get("scan"):
            reading = rows["scan"][-1]
            if reading.stamp_s != self._last_scan:
                self._last_scan = reading.stamp_s
                g = self._run.twin.sensors["scan"].info
                self._scan.log(m.LaserScan(
                    timestamp=_stamp(m, reading.stamp_s), frame_id=g.frame, pose=_planar_pose(m, 0.0, 0.0, 0.0),
                    start_angle=g.angle_min_rad, end_angle=g.angle_min_rad + g.angle_increment_rad * (g.rays - 1),
                    ranges=np.asarray(reading.ranges_m, dtype=float).tolist()), log_time=ns)
                self.messages += 1
        for name in self._events:
            if not rows.get(name):
                continue
            reading = rows[name][-1]
            sides, word = EVENT_SENSORS[name]
            on = [side for side in sides if getattr(reading, side) > 0.5]
            before = self._previous.get(name, [])
            self._previous[name] = on
            if on == before:
                continue
            text = f"{name}: {', '.join(on)} {word}" if on else f"{name}: all released"
            self._log.log(m.Log(timestamp=stamp, level=m.LogLevel.Warning if on else m.LogLevel.Info, message=text,
                                name=name), log_time=ns)
            self.messages += 1

    def close(self) -> None:
        if self.server is not None:
            self.server.stop()
            self.server = None
