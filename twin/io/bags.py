"""Robot logs in and out: ROS 1 .bag and ROS 2 bags (a folder with metadata.yaml, or one .mcap or .db3 file).

Reading (``read_log`` of a :class:`LogSource`): the velocity commands (geometry_msgs/Twist or TwistStamped)
and the odometry (nav_msgs/Odometry, whose twist is the measurement) become a
:class:`~twin.reduced.events.RobotLog`, each stream on its own clock: header stamps where a message has them,
the bag's receive time otherwise (``LogSource.time_source`` overrides). Nothing is resampled. Two CSVs are read
too, told apart by their header row: the two-stream CSV (stream, t, v, omega: twin/io/streamcsv.py, what
``twin convert`` writes) and the one-grid CSV of earlier versions (t, v_cmd, omega_cmd, v, omega).

Writing (``write_run_bag``, ``write_excitation_bag``): what the Kobuki's ROS driver would publish, stamped
in simulated time: the commands, /odom from the encoders, /tf, /joint_states, and what a real robot has
not: /ground_truth from MuJoCo and the /reference. A run's bag also has /tf_static (latched) and, for the
sensors the twin carries, the Kobuki's events, its core state (kobuki_msgs, twin/io/kobuki_msgs.py) and
/scan. The extension picks the format: .mcap (ROS 2, MCAP),
.db3 (ROS 2, sqlite3), .bag (ROS 1). A ROS 2 bag is one file, as Foxglove and ``rerun mcap convert``
open it. Messages are serialised in bulk (twin/io/rosmsg.py) and written atomically.

rosbags (pure Python, no ROS install) does the reading and writing.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, get_args

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from twin.errors import ConfigError, ParameterError
from twin.io import kobuki_msgs
from twin.io.atomic import atomic_path
from twin.io.datafiles import read_velocity_csv
from twin.io.rosmsg import _get, check_round_trip, learn_layout, read_many, serialize_many
from twin.io.streamcsv import is_stream_text, read_stream_csv, read_text
from twin.limits import KOBUKI_COMMAND_TIMEOUT_S, MAX_COMMAND_TIMEOUT_S
from twin.reduced.events import RobotLog, Stream
from twin.robot.sensors import ImuReading
from twin.robot.sensors.base import ScanGeometry, ScanReading
from twin.state import Frame, PlanarState, SensorTrace, Signals

CMD_TOPICS = ("/mobile_base/commands/velocity", "/cmd_vel")
ODOM_TOPIC = "/odom"
TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
IMU = "sensor_msgs/msg/Imu"
LASER_SCAN = "sensor_msgs/msg/LaserScan"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TF_STATIC_TOPIC = "/tf_static"
TimeSource = Literal["auto", "header", "receive"]
"""Which stamps time a message: its header's, the recorder's (receive), or the header's where it has one."""
TIME_SOURCES: tuple[TimeSource, ...] = get_args(TimeSource)
#: Commands and odometry further apart than this (the end of one before the start of the other) are on two
#: clocks; closer, they are one short log (commands sent just before the odometry starts, say).
CLOCK_GAP_S = 10.0
BagFormat = Literal["ros1", "mcap", "sqlite3", "ros2-folder"]
FORMATS: dict[str, BagFormat] = {".bag": "ros1", ".mcap": "mcap", ".db3": "sqlite3"}
#: The Kobuki driver's frames and joints (kobuki_node defaults).
ODOM_FRAME, BASE_FRAME, TRUTH_FRAME = "odom", "base_footprint", "base_footprint_ground_truth"
JOINTS = ("wheel_left_joint", "wheel_right_joint")
#: Odometry covariances [m^2, rad^2, (m/s)^2, (rad/s)^2]: planar state observed, z/roll/pitch not (kobuki_node
#: reports a large value for the unobserved ones too).
POSE_VARIANCE = (1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-3)
TWIST_VARIANCE = (1e-3, 1e6, 1e6, 1e6, 1e6, 1e-3)
#: Imu covariances [rad^2, (rad/s)^2]: yaw and yaw rate observed, roll/pitch and accelerations not (-1:
#: "no estimate", as sensor_msgs/Imu defines it).
YAW_VARIANCE, YAW_RATE_VARIANCE = 1e-4, 1e-4


#: tf2_msgs/TFMessage is not in rosbags' ROS 1 (Noetic) store; its definition, as tf2_msgs ships it.
_TF_MESSAGE = "geometry_msgs/TransformStamped[] transforms"


#: /tf_static's durability in a ROS 2 bag: transient local, depth 1, as tf2's static broadcaster offers it, so
#: that `ros2 bag play` re-latches it for late subscribers (ROS 1 bags mark the connection latching).
STATIC_QOS = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, QosTime(0, 0),
                 QosTime(0, 0), QosLiveliness.AUTOMATIC, QosTime(0, 0), False)


@functools.cache
def _typestore(ros1: bool):
    """rosbags' store of the ROS distribution (Noetic, Humble) with tf2_msgs and the Kobuki's messages."""
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if TF_MESSAGE not in store.types:
        store.register(get_types_from_msg(_TF_MESSAGE, TF_MESSAGE))
    store.register(kobuki_msgs.types(ros1))
    return store


def message_definition(typename: str, ros1: bool) -> tuple[str, str] | None:
    """A kobuki type's definition and digest as the bags store it (twin/io/kobuki_msgs.py); None for the other
    types, whose definitions rosbags renders itself."""
    if typename.split("/", 1)[0] != kobuki_msgs.PACKAGES[ros1]:
        return None
    return kobuki_msgs.full_definition(_typestore(ros1), typename, ros1)


# ------------------------------------------------------------------ reading
def bag_format(path: Path) -> BagFormat:
    """ros1, mcap, sqlite3 or ros2-folder; a ConfigError naming the path otherwise."""
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise ConfigError(f"{path}: a ROS 2 bag folder needs its metadata.yaml (none there)")
        return "ros2-folder"
    if path.suffix in FORMATS:
        return FORMATS[path.suffix]
    raise ConfigError(f"{path}: unknown log format (expected .csv, .bag, .mcap, .db3 or a ROS 2 bag folder)")


def _choose(topics: dict[str, str], wanted: str | None, kinds: tuple[str, ...], defaults: tuple[str, ...],
            what: str, parameter: str, path: Path) -> str:
    """The topic named by LogSource's ``parameter`` (cmd_topic, odom_topic), or the default one."""
    candidates = sorted(t for t, k in topics.items() if k in kinds)
    if wanted is not None:
        if wanted not in topics:
            raise ParameterError(parameter, f"{wanted}: no such topic in {path} (topics of type {', '.join(kinds)}: "
                                            f"{', '.join(candidates) or 'none'})")
        if topics[wanted] not in kinds:
            raise ParameterError(parameter, f"{wanted} is a {topics[wanted]} in {path}, not {' or '.join(kinds)}")
        return wanted
    for name in defaults:
        if name in candidates:
            return name
    if not candidates:
        raise ConfigError(f"{path}: no {what} topic ({' or '.join(kinds)}) in the bag")
    if len(candidates) > 1:
        raise ParameterError(parameter, f"{path}: {len(candidates)} {what} topics, name one: {', '.join(candidates)}")
    return candidates[0]


@dataclass(frozen=True)
class _Messages:
    receive_s: np.ndarray
    header_s: np.ndarray | None
    v: np.ndarray
    omega: np.ndarray
    first: object
    """The first message, deserialised (frame names)."""


def _read_topic(reader, conn, stamped: bool, paths: tuple[str, str]) -> _Messages:
    raws, receive = [], []
    for _, timestamp, raw in reader.messages(connections=[conn]):
        raws.append(bytes(raw))
        receive.append(timestamp)
    if not raws:
        raise ConfigError(f"{conn.topic}: no messages")
    first = reader.deserialize(raws[0], conn.msgtype)
    fields = list(paths) + (["header.stamp.sec", "header.stamp.nanosec"] if stamped else [])
    values = None
    ros1, store = not reader.is2, reader.typestore
    try:
        layout = learn_layout(store, conn.msgtype, first, ros1)
        values = read_many(layout, raws, fields)
        if values is not None and not all(check_round_trip(store, layout, raws[i], ros1, fields,
                                                           {p: values[p][i] for p in fields}) for i in (0, -1)):
            values = None
    except ValueError:  # a layout that cannot be learned: the slow path below
        values = None
    if values is None:  # frames of different lengths, or an unknown layout: one message at a time
        msgs = [reader.deserialize(r, conn.msgtype) for r in raws]
        values = {p: np.array([float(_get(m, p)) for m in msgs]) for p in fields}
    header = None
    if stamped:
        header = values["header.stamp.sec"].astype(float) + 1e-9 * values["header.stamp.nanosec"].astype(float)
    return _Messages(np.array(receive, dtype=float) * 1e-9, header, np.asarray(values[paths[0]], float),
                     np.asarray(values[paths[1]], float), first)


def _times(messages: _Messages, source: TimeSource, topic: str, path: Path) -> tuple[np.ndarray, TimeSource]:
    if source == "header" and messages.header_s is None:
        raise ParameterError("time_source", f"{path}: {topic} has no header stamps (a {TWIST}); use receive or auto")
    use = "header" if (source == "header" or (source == "auto" and messages.header_s is not None)) else "receive"
    t = messages.header_s if use == "header" else messages.receive_s
    if use == "header" and t.size > 1 and not np.any(t):
        raise ParameterError("time_source", f"{path}: {topic}: every header stamp is zero (the publisher never set "
                                            f"them); use receive")
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = int(back[0]) + 1
        raise ConfigError(f"{path}: {topic}: {use} stamps go backwards at message {k + 1} "
                          f"({t[k]:.6f} s after {t[k - 1]:.6f} s)")
    return t, use


def _check_clocks(path: Path, *streams: tuple[str, np.ndarray, str]) -> None:
    """Commands and odometry on one clock: their spans must overlap. Apart by hours or years (a header stamped
    with sim time beside one with wall time, a robot's clock against the recorder's), no dead time explains it."""
    (a, ta, sa), (b, tb, sb) = streams
    gap = max(float(ta[0]) - float(tb[-1]), float(tb[0]) - float(ta[-1]))
    if gap > CLOCK_GAP_S:
        raise ParameterError("time_source", f"{path}: {a} ({sa} stamps {ta[0]:.3f}..{ta[-1]:.3f} s) and {b} ({sb} "
                                            f"stamps {tb[0]:.3f}..{tb[-1]:.3f} s) do not overlap ({gap:.4g} s apart): "
                                            f"the two streams are on different clocks; try receive, or fix the stamps")


def command_timeout_text(timeout_s: float | None) -> str:
    """How the log's commands were held, as the reports print it."""
    if timeout_s is None:
        return "commands held until the next one (--command-timeout none)"
    return f"commands held until a {timeout_s:g} s timeout (the Kobuki's; --command-timeout to change)"


@dataclass(frozen=True)
class LogSource:
    """What names a robot's log and how to read it (``read_log``): the file or ROS 2 bag folder, the two topics,
    the clock, a window and how long the robot held a command. Checked when made: an error names the field."""

    path: Path
    """A ROS 1 .bag, a ROS 2 bag (a folder with metadata.yaml, or one .mcap or .db3 file) or a CSV: the
    two-stream one (stream,t,v,omega) or the one-grid one (t,v_cmd,omega_cmd,v,omega)."""
    cmd_topic: str | None = None
    """The Twist or TwistStamped topic; None: /mobile_base/commands/velocity, else /cmd_vel, else the only one."""
    odom_topic: str | None = None
    """The nav_msgs/Odometry topic; None: /odom, else the only one."""
    time_source: TimeSource = "auto"
    """Header stamps or the bag's receive times; auto: the header where a message has one."""
    start_s: float | None = None
    """Start of the window, in seconds from the first message of either stream; None: the log's start."""
    end_s: float | None = None
    """End of the window, in the same seconds; None: the log's end."""
    command_timeout_s: float | None = KOBUKI_COMMAND_TIMEOUT_S
    """How long the robot holds a command without a new one (the Kobuki's 0.6 s); None: for ever, until the
    next (as the MRCLAM Creates)."""

    def __post_init__(self):
        object.__setattr__(self, "path", Path(self.path))
        timeout = self.command_timeout_s
        if timeout is not None and not (math.isfinite(timeout) and 0.0 < timeout <= MAX_COMMAND_TIMEOUT_S):
            raise ParameterError("command_timeout_s", f"must be above 0 and at most {MAX_COMMAND_TIMEOUT_S:g} s, or "
                                                      f"None, got {timeout!r}")
        if self.time_source not in TIME_SOURCES:
            raise ParameterError("time_source", f"must be one of {', '.join(TIME_SOURCES)}, got {self.time_source!r}")
        for name in ("start_s", "end_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(name, f"must be a finite number of seconds, at least 0, got {value!r}")
        if self.end_s is not None and not self.end_s > (self.start_s or 0.0):
            raise ParameterError("end_s", f"{self.end_s:g} s is not after the window's start "
                                          f"({self.start_s or 0.0:g} s)")
        if self.is_csv:
            given = [n for n, v in (("cmd_topic", self.cmd_topic), ("odom_topic", self.odom_topic),
                                    ("time_source", None if self.time_source == "auto" else self.time_source))
                     if v is not None]
            if given:
                raise ParameterError(given[0], "a CSV log has no topics or stamps to choose; only with a bag")

    @property
    def is_csv(self) -> bool:
        return self.path.suffix == ".csv"

    @classmethod
    def of(cls, source: LogSource | str | Path) -> LogSource:
        """A LogSource as given, or a path's with every default."""
        return source if isinstance(source, LogSource) else cls(Path(source))


def read_log(source: LogSource | str | Path) -> RobotLog:
    """A robot's commands and odometry from a CSV or a bag, each stream on its own clock.

    Times are seconds from the first message of either stream; the source's window selects in those seconds.
    ``meta`` records the format, topics, time source, counts, the command timeout and the odometry's frames."""
    source = LogSource.of(source)
    path = source.path
    if not path.exists():
        raise ConfigError(f"{path}: log file not found")
    if source.is_csv and path.is_file():
        log = _log_from_csv(path)
    else:
        log = _log_from_bag(path, source.cmd_topic, source.odom_topic, source.time_source)
    if source.start_s is not None or source.end_s is not None:
        lo = 0.0 if source.start_s is None else source.start_s
        hi = math.inf if source.end_s is None else source.end_s
        windowed = log.window(lo, hi)
        if windowed.measurements.n < 2:
            raise ConfigError(f"{path}: the window {lo:g}..{hi:g} s holds no measurements "
                              f"(the log spans 0..{log.duration_s:g} s)")
        windowed.meta.update(window_s=[lo, None if hi == math.inf else hi])
        log = windowed
    log.meta["command_timeout_s"] = source.command_timeout_s
    return dataclasses.replace(log, timeout_s=source.command_timeout_s)


def _log_from_csv(path: Path) -> RobotLog:
    if is_stream_text(read_text(path)):
        return _log_from_stream_csv(path)
    record = read_velocity_csv(path)
    t = record.t - record.t[0]
    meta = {"path": str(path), "format": "csv", "cmd_topic": None, "odom_topic": None, "time_source": "csv column t",
            "n_cmd": record.n, "n_odom": record.n, "kobuki_odometry": True}
    return RobotLog(Stream(t, record.v_cmd, record.omega_cmd), Stream(t, record.v, record.omega), str(path),
                    meta=meta)


def _log_from_stream_csv(path: Path) -> RobotLog:
    """The two-stream CSV (twin/io/streamcsv.py): each stream on its own clock, the measurement model its header
    names (``mean`` where it names none)."""
    table = read_stream_csv(path)
    c, m = table.commands, table.measurements
    t0 = float(min(c.t_s[0], m.t_s[0]))
    measurement = table.measurement or "mean"
    meta = {"path": str(path), "format": "stream-csv", "cmd_topic": None, "odom_topic": None,
            "time_source": "csv column t, each stream's own", "n_cmd": c.n, "n_odom": m.n,
            "kobuki_odometry": measurement == "mean", "measurement": measurement,
            "measurement_from": "the file's header" if table.measurement else "the CSV default", "t0_s": t0}
    return RobotLog(Stream(c.t_s - t0, c.v, c.omega), Stream(m.t_s - t0, m.v, m.omega), str(path), meta=meta)


def _log_from_bag(path: Path, cmd_topic, odom_topic, time_source: TimeSource) -> RobotLog:
    fmt = bag_format(path)
    ros1 = fmt == "ros1"
    try:
        with AnyReader([path], default_typestore=_typestore(ros1)) as reader:
            topics = {c.topic: c.msgtype for c in reader.connections}
            cmd = _choose(topics, cmd_topic, (TWIST, TWIST_STAMPED), CMD_TOPICS, "velocity command",
                          "cmd_topic", path)
            odom = _choose(topics, odom_topic, (ODOMETRY,), (ODOM_TOPIC,), "odometry", "odom_topic", path)
            conns = {c.topic: c for c in reader.connections}
            stamped = topics[cmd] == TWIST_STAMPED
            prefix = "twist." if stamped else ""
            commands = _read_topic(reader, conns[cmd], stamped, (f"{prefix}linear.x", f"{prefix}angular.z"))
            odometry = _read_topic(reader, conns[odom], True, ("twist.twist.linear.x", "twist.twist.angular.z"))
    except ConfigError:
        raise
    except Exception as exc:  # rosbags raises its own errors for truncated, corrupt or foreign files
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"{path}: not a readable {fmt} bag ({text})") from None
    t_cmd, cmd_source = _times(commands, time_source, cmd, path)
    t_odom, odom_source = _times(odometry, time_source, odom, path)
    for topic, msgs, t, fields in ((cmd, commands, t_cmd, (f"{prefix}linear.x", f"{prefix}angular.z")),
                                   (odom, odometry, t_odom, ("twist.twist.linear.x", "twist.twist.angular.z"))):
        for name, values in zip(fields, (msgs.v, msgs.omega), strict=True):
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                k = int(bad[0])
                raise ConfigError(f"{path}: {topic}: {name} is {values[k]} at message {k + 1} ({t[k]:.6f} s; "
                                  f"{bad.size} non-finite values in all): a log must hold finite velocities")
    repeated = np.flatnonzero(np.diff(t_odom) == 0)
    if repeated.size:
        k = int(repeated[0]) + 1
        raise ConfigError(f"{path}: {odom}: {odom_source} stamp {t_odom[k]:.6f} s repeats at message {k + 1} "
                          f"({repeated.size} repeats in all): each odometry message needs its own instant (the "
                          f"interval-mean measurement divides by the time between them)")
    _check_clocks(path, (cmd, t_cmd, cmd_source), (odom, t_odom, odom_source))
    t0 = min(t_cmd[0], t_odom[0])
    child = getattr(odometry.first, "child_frame_id", "")
    meta = {"path": str(path), "format": fmt, "cmd_topic": cmd, "odom_topic": odom,
            "time_source": {"commands": cmd_source, "odometry": odom_source}, "n_cmd": int(t_cmd.size),
            "n_odom": int(t_odom.size), "odom_frames": [odometry.first.header.frame_id, child],
            "kobuki_odometry": child == BASE_FRAME, "t0_s": float(t0)}
    return RobotLog(Stream(t_cmd - t0, commands.v, commands.omega), Stream(t_odom - t0, odometry.v, odometry.omega),
                    str(path), meta=meta)


# ------------------------------------------------------------------ writing
@dataclass
class _Topic:
    name: str
    msgtype: str
    times_s: np.ndarray
    template: object
    columns: dict[str, np.ndarray]
    latched: bool = False
    """Latched (ROS 1) or transient local (ROS 2): what a late subscriber is still given (/tf_static)."""


def _stamp_columns(times_s: np.ndarray, prefix: str = "header.stamp.") -> dict[str, np.ndarray]:
    ns = np.round(np.asarray(times_s) * 1e9).astype(np.int64)
    return {f"{prefix}sec": ns // 1_000_000_000, f"{prefix}nanosec": ns % 1_000_000_000}


def _header(store, frame: str, ros1: bool):
    Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    return Header(seq=0, stamp=Time(sec=0, nanosec=0), frame_id=frame) if ros1 else Header(
        stamp=Time(sec=0, nanosec=0), frame_id=frame)


def _odometry_template(store, frame: str, child: str, ros1: bool):
    T = store.types
    cov_pose = np.zeros(36)
    cov_pose[::7] = POSE_VARIANCE
    cov_twist = np.zeros(36)
    cov_twist[::7] = TWIST_VARIANCE
    pose = T["geometry_msgs/msg/PoseWithCovariance"](
        pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                                         orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
        covariance=cov_pose)
    twist = T["geometry_msgs/msg/TwistWithCovariance"](twist=_twist(store), covariance=cov_twist)
    return T[ODOMETRY](header=_header(store, frame, ros1), child_frame_id=child, pose=pose, twist=twist)


def _twist(store):
    V = store.types["geometry_msgs/msg/Vector3"]
    return store.types[TWIST](linear=V(x=0.0, y=0.0, z=0.0), angular=V(x=0.0, y=0.0, z=0.0))


def _odometry_columns(times, x, y, theta, v, omega) -> dict:
    return {**_stamp_columns(times), "pose.pose.position.x": x, "pose.pose.position.y": y,
            "pose.pose.orientation.z": np.sin(np.asarray(theta) / 2), "pose.pose.orientation.w":
                np.cos(np.asarray(theta) / 2), "twist.twist.linear.x": v, "twist.twist.angular.z": omega}


def _tf_template(store, ros1: bool):
    T = store.types
    transform = T["geometry_msgs/msg/TransformStamped"](
        header=_header(store, ODOM_FRAME, ros1), child_frame_id=BASE_FRAME,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
    return T["tf2_msgs/msg/TFMessage"](transforms=[transform])


def _joint_template(store, ros1: bool):
    return store.types["sensor_msgs/msg/JointState"](header=_header(store, "", ros1), name=list(JOINTS),
                                                     position=np.zeros(2), velocity=np.zeros(2), effort=np.zeros(2))


def _imu_template(store, frame: str, ros1: bool):
    """sensor_msgs/Imu as the twin's IMU fills it: yaw and yaw rate observed, roll and pitch unobserved (a
    large variance), no acceleration (-1: "no estimate")."""
    T = store.types
    V = T["geometry_msgs/msg/Vector3"]
    return T[IMU](header=_header(store, frame, ros1),
                  orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                  orientation_covariance=np.array([1e6, 0, 0, 0, 1e6, 0, 0, 0, YAW_VARIANCE]),
                  angular_velocity=V(x=0.0, y=0.0, z=0.0),
                  angular_velocity_covariance=np.array([1e6, 0, 0, 0, 1e6, 0, 0, 0, YAW_RATE_VARIANCE]),
                  linear_acceleration=V(x=0.0, y=0.0, z=0.0),
                  linear_acceleration_covariance=np.array([-1.0] + [0.0] * 8))


def sensor_topics(store, ros1: bool, t, trace: SensorTrace) -> list[_Topic]:
    """A sensor's readings at times ``t`` as its topic (nothing for a sensor with no topic). A sensor with a
    new kind of reading adds its case here (and in twin/ros/messages.py for the live node)."""
    if trace.topic is None:
        return []
    cols = trace.signals
    if trace.reading is PlanarState:
        return [_Topic(trace.topic, ODOMETRY, t, _odometry_template(store, ODOM_FRAME, BASE_FRAME, ros1),
                       _odometry_columns(t, cols.x, cols.y, cols.theta, cols.v, cols.omega))]
    if trace.reading is ImuReading:
        half = np.asarray(cols.heading_rad) / 2
        return [_Topic(trace.topic, IMU, t, _imu_template(store, BASE_FRAME, ros1), {
            **_stamp_columns(t), "orientation.z": np.sin(half), "orientation.w": np.cos(half),
            "angular_velocity.z": cols.yaw_rate_rad_s})]
    if trace.reading in kobuki_msgs.SWITCHES:
        return [_event_topic(store, ros1, t, trace)]
    if trace.reading is ScanReading:
        return [_scan_topic(store, ros1, t, trace)]
    raise ConfigError(f"{trace.topic}: no bag message for a {trace.reading.__name__} reading (twin/io/bags.py)")


def _event_topic(store, ros1: bool, t, trace: SensorTrace) -> _Topic:
    """A switch sensor's events (BumperEvent, CliffEvent, WheelDropEvent): one message per switch that changed,
    at the tick it changed (twin/io/kobuki_msgs.py ``events``). Bag time is that tick's."""
    kind = kobuki_msgs.SWITCHES[trace.reading]
    typename = kobuki_msgs.msgtype(kind.message, ros1)
    found = kobuki_msgs.events(kind, dict(trace.signals.items()))
    ticks = found.pop("tick")
    template = store.types[typename](**{name: 0 for name in found})
    return _Topic(trace.topic, typename, np.asarray(t)[ticks], template, found)


def _scan_topic(store, ros1: bool, t, trace: SensorTrace) -> _Topic:
    """A laser's scans as sensor_msgs/LaserScan, one message per new scan (a reading repeats at the ticks
    between scans): stamped when its first ray was cast, in the frame its ScanGeometry names. A ray with no
    hit stays +inf (LaserScan's convention for "nothing within range_max")."""
    geometry = trace.info
    if not isinstance(geometry, ScanGeometry):
        raise ConfigError(f"{trace.topic}: a scan's trace needs its ScanGeometry (the sensor's info) for "
                          f"LaserScan's frame and angles")
    stamps = np.asarray(trace.signals.stamp_s, dtype=float)
    ranges = np.asarray(trace.arrays["ranges_m"], dtype=float)
    if ranges.ndim != 2 or ranges.shape[1] != geometry.rays:
        raise ConfigError(f"{trace.topic}: {ranges.shape[-1]} ranges per scan, its geometry says {geometry.rays}")
    new = np.flatnonzero(np.r_[True, np.diff(stamps) != 0])
    T = store.types
    template = T[LASER_SCAN](
        header=_header(store, geometry.frame, ros1), angle_min=geometry.angle_min_rad,
        angle_max=geometry.angle_min_rad + (geometry.rays - 1) * geometry.angle_increment_rad,
        angle_increment=geometry.angle_increment_rad, time_increment=geometry.time_increment_s,
        scan_time=geometry.scan_time_s, range_min=geometry.range_min_m, range_max=geometry.range_max_m,
        ranges=np.zeros(geometry.rays, dtype=np.float32), intensities=np.zeros(0, dtype=np.float32))
    return _Topic(trace.topic, LASER_SCAN, np.asarray(t)[new], template,
                  {**_stamp_columns(stamps[new]), "ranges": ranges[new]})


def static_tf_topic(store, ros1: bool, t0: float, frames: list[Frame]) -> _Topic:
    """/tf_static: the robot's fixed frames (base_footprint -> base_link -> each sensor's site), one latched
    message at the start."""
    T = store.types
    transforms = []
    for f in frames:
        (x, y, z), (qw, qx, qy, qz) = (map(float, f.xyz_m), map(float, f.quat_wxyz))  # floats, never ints
        transforms.append(T["geometry_msgs/msg/TransformStamped"](
            header=_header(store, f.parent, ros1), child_frame_id=f.child, transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
                rotation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))))
    columns = {}
    for i in range(len(frames)):
        columns.update(_stamp_columns([t0], f"transforms[{i}].header.stamp."))
    return _Topic(TF_STATIC_TOPIC, TF_MESSAGE, np.array([t0]), T[TF_MESSAGE](transforms=transforms), columns,
                  latched=True)


def core_topic(store, ros1: bool, t, sensors: dict[str, SensorTrace], wheels, voltages, drive) -> list[_Topic]:
    """/mobile_base/sensors/core (SensorState) at every tick, for a twin that carries any of the Kobuki's
    switches (bumpers, cliffs, wheel drops); none otherwise: without them its bitmasks would claim sensors the
    twin does not have. ``wheels`` as :func:`robot_topics` takes it, ``voltages`` (left, right) [V]."""
    switches = {trace.reading: dict(trace.signals.items()) for trace in sensors.values()
                if trace.reading in kobuki_msgs.SWITCHES}
    if not switches:
        return []
    if drive is None or voltages is None:
        raise ConfigError(f"{kobuki_msgs.CORE_TOPIC}: the core state needs the drive's parameters and voltages")
    typename = kobuki_msgs.msgtype("SensorState", ros1)
    columns = kobuki_msgs.core_columns(t, switches, wheels[0:2], voltages, wheels[4:6], drive)
    fields = {f.name: 0 for f in dataclasses.fields(store.types[typename]) if f.name != "header"}
    fields.update({name: np.zeros(n, dtype=np.uint16 if name != "current" else np.uint8)
                   for name, n in kobuki_msgs.CORE_ARRAYS.items()})
    template = store.types[typename](header=_header(store, "", ros1), **fields)
    return [_Topic(kobuki_msgs.CORE_TOPIC, typename, t, template, {**_stamp_columns(t), **columns})]


def robot_topics(store, ros1: bool, t, cmd_v, cmd_w, sensors: dict[str, SensorTrace], truth, wheels,
                 reference=None, *, frames: list[Frame] = (), voltages=None, drive=None) -> list[_Topic]:
    """The topics of a twin run: the commands, each sensor's topic, /tf from the odometry, the joints,
    ground truth and the clock. ``truth`` is (x, y, theta, v, omega) columns, ``wheels`` (angle left/right
    [rad], speed left/right [rad/s], torque left/right [N m]), ``reference`` (x, y, theta).
    A command is sent at every tick but the last (nothing follows it). ``frames``: the robot's fixed frames,
    /tf_static; a scan's frame must be one of them. ``voltages`` (left, right) [V] and ``drive`` (the model's
    DriveParams): for the core state of a twin with the Kobuki's switches (:func:`core_topic`)."""
    T = store.types
    sent = slice(None, -1)
    topics = [_Topic(CMD_TOPICS[0], TWIST, t[sent], _twist(store),
                     {"linear.x": np.asarray(cmd_v)[sent], "angular.z": np.asarray(cmd_w)[sent]})]
    if frames:
        topics.append(static_tf_topic(store, ros1, float(t[0]), list(frames)))
        named = {f.child for f in frames} | {f.parent for f in frames}
        for trace in sensors.values():
            frame = getattr(trace.info, "frame", None)
            if isinstance(trace.info, ScanGeometry) and frame not in named:
                raise ConfigError(f"{trace.topic}: its frame {frame!r} is not one of /tf_static's "
                                  f"({', '.join(sorted(named))})")
    for trace in sensors.values():
        topics.extend(sensor_topics(store, ros1, t, trace))
    topics.extend(core_topic(store, ros1, t, sensors, wheels, voltages, drive))
    if "odometry" in sensors:
        odom = sensors["odometry"].signals
        topics.append(_Topic("/tf", "tf2_msgs/msg/TFMessage", t, _tf_template(store, ros1), {
            **_stamp_columns(t, "transforms[0].header.stamp."),
            "transforms[0].transform.translation.x": odom.x, "transforms[0].transform.translation.y": odom.y,
            "transforms[0].transform.rotation.z": np.sin(np.asarray(odom.theta) / 2),
            "transforms[0].transform.rotation.w": np.cos(np.asarray(odom.theta) / 2)}))
    topics += [
        _Topic("/joint_states", "sensor_msgs/msg/JointState", t, _joint_template(store, ros1), {
            **_stamp_columns(t), "position[0]": wheels[0], "position[1]": wheels[1], "velocity[0]": wheels[2],
            "velocity[1]": wheels[3], "effort[0]": wheels[4], "effort[1]": wheels[5]}),
        _Topic("/ground_truth", ODOMETRY, t, _odometry_template(store, ODOM_FRAME, TRUTH_FRAME, ros1),
               _odometry_columns(t, *truth)),
        _Topic("/clock", "rosgraph_msgs/msg/Clock", t,
               T["rosgraph_msgs/msg/Clock"](clock=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0)),
               _stamp_columns(t, "clock.")),
    ]
    if reference is not None:
        pose = T["geometry_msgs/msg/PoseStamped"](header=_header(store, ODOM_FRAME, ros1), pose=T[
            "geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                                      orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
        topics.append(_Topic("/reference", "geometry_msgs/msg/PoseStamped", t, pose, {
            **_stamp_columns(t), "pose.position.x": reference[0], "pose.position.y": reference[1],
            "pose.orientation.z": np.sin(np.asarray(reference[2]) / 2),
            "pose.orientation.w": np.cos(np.asarray(reference[2]) / 2)}))
    return topics


def write_bag(path: str | Path, topics: list[_Topic]) -> Path:
    """Write the topics to a bag whose format the extension picks; atomically (a temporary file, renamed)."""
    path = Path(path)
    if path.suffix not in FORMATS:
        raise ConfigError(f"{path}: unknown bag extension (expected {', '.join(FORMATS)})")
    if path.is_dir():
        raise ConfigError(f"{path}: is a folder, expected a bag file name")
    if not path.parent.is_dir():
        raise ConfigError(f"{path}: folder {path.parent} does not exist")
    fmt = FORMATS[path.suffix]
    ros1 = fmt == "ros1"
    store = _typestore(ros1)
    serialized = []
    for topic in topics:
        layout = learn_layout(store, topic.msgtype, topic.template, ros1)
        serialized.append((topic, serialize_many(layout, topic.columns, len(topic.times_s))))
    with atomic_path(path, suffix=path.suffix + ".part") as tmp:
        if ros1:
            tmp.unlink()
            with Writer1(tmp) as writer:
                _write_all(writer, store, serialized, ros1)
        else:
            with tempfile.TemporaryDirectory(dir=path.parent) as work:
                folder = Path(work) / "bag"
                plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
                with Writer2(folder, version=9, storage_plugin=plugin) as writer:
                    _write_all(writer, store, serialized, ros1)
                inner = next(folder.glob(f"*{path.suffix}"))
                shutil.move(str(inner), tmp)
    return path


def _write_all(writer, store, serialized, ros1: bool) -> None:
    connections = {}
    for topic, _ in serialized:
        options = {}
        definition = message_definition(topic.msgtype, ros1)
        if definition is not None:  # the package's own text, as `rosbag record` stores it
            options = {"msgdef": definition[0], ("md5sum" if ros1 else "rihs01"): definition[1]}
        if topic.latched:
            options.update({"latching": 1} if ros1 else {"offered_qos_profiles": [STATIC_QOS]})
        connections[topic.name] = writer.add_connection(topic.name, topic.msgtype, typestore=store, **options)
    # one stream in time order, as a recorder writes it
    events = sorted(((int(round(t * 1e9)), i, k) for i, (topic, _) in enumerate(serialized)
                     for k, t in enumerate(topic.times_s)))
    for ns, i, k in events:
        topic, raws = serialized[i]
        writer.write(connections[topic.name], ns, raws[k])


def write_run_bag(result, path: str | Path) -> Path:
    """A tracking run (twin.studies.tracking.TrackingResult) as the twin's topics; ROS time = simulated time."""
    path = Path(path)
    ros1 = path.suffix == ".bag"
    twin = result.plants["twin"]
    drive, wheels = twin.drive, twin.wheel_angles
    topics = robot_topics(
        _typestore(ros1), ros1, result.t, twin.command.v, twin.command.omega, twin.sensors,
        (twin.pose.x, twin.pose.y, twin.pose.theta, twin.velocity.v, twin.velocity.omega),
        (wheels.left_rad, wheels.right_rad, drive.wheel_speed_left_rad_s, drive.wheel_speed_right_rad_s,
         drive.torque_left_N_m, drive.torque_right_N_m),
        reference=(result.reference.x, result.reference.y, result.reference.theta), frames=result.frames,
        voltages=(drive.voltage_left_V, drive.voltage_right_V), drive=result.drive)
    return write_bag(path, topics)


def write_excitation_bag(run, path: str | Path) -> Path:
    """An identification excitation (twin.studies.excitation_run.ExcitationRun): what was fitted."""
    path = Path(path)
    ros1 = path.suffix == ".bag"
    r, odo, drive, wheels = run.record, run.odometry_pose, run.drive, run.wheel_angles
    # What the identifier fitted: the odometry's pose and the record's velocities (its own measurement).
    odometry = np.column_stack([odo.x, odo.y, odo.theta, r.v, r.omega, r.t])
    sensors = {"odometry": SensorTrace(ODOM_TOPIC, PlanarState, Signals(PlanarState._fields, odometry))}
    topics = robot_topics(
        _typestore(ros1), ros1, r.t, r.v_cmd, r.omega_cmd, sensors,
        (run.truth_pose.x, run.truth_pose.y, run.truth_pose.theta, run.truth_v, run.truth_omega),
        (wheels.left_rad, wheels.right_rad, drive.wheel_speed_left_rad_s, drive.wheel_speed_right_rad_s,
         drive.torque_left_N_m, drive.torque_right_N_m))
    return write_bag(path, topics)


def write_log_bag(log: RobotLog, path: str | Path, *, cmd_topic: str = "/cmd_vel", child_frame: str = "base_link",
                  pose: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> Path:
    """A robot log as a bag: its commands as Twist (bag time = command time) and its measured velocities as
    Odometry stamped at their own instants, with ``pose`` (x [m], y [m], heading [rad] at each measurement) or
    pose fields zero. For converting other data sets to bags (twin/io/convert.py). The child frame tells
    ``read_log`` how the velocities were measured: base_footprint, the Kobuki's, reads as interval means."""
    path = Path(path)
    ros1 = path.suffix == ".bag"
    store = _typestore(ros1)
    c, m = log.commands, log.measurements
    x, y, theta = (np.zeros(m.n),) * 3 if pose is None else pose
    if not all(np.shape(a) == (m.n,) for a in (x, y, theta)):
        raise ConfigError(f"{path}: the pose needs one x, y, heading per measurement ({m.n})")
    topics = [
        _Topic(cmd_topic, TWIST, c.t_s, _twist(store), {"linear.x": c.v, "angular.z": c.omega}),
        _Topic(ODOM_TOPIC, ODOMETRY, m.t_s, _odometry_template(store, ODOM_FRAME, child_frame, ros1),
               _odometry_columns(m.t_s, x, y, theta, m.v, m.omega)),
    ]
    return write_bag(path, topics)
