"""The twin's state as ROS messages, for ROS 1 and ROS 2 alike, with the Kobuki driver's frames and joint names.

Every builder takes a :class:`Kit`: how its ROS makes a message of a type (rosbags' names,
``nav_msgs/msg/Odometry``) and a stamp. ROS 1's kit (twin/ros/messages.py) gives genpy classes, ROS 2's
(twin/ros2/messages.py) cyclonedds structs made from the ROS 2 definitions; the fields are the same, so one
builder fills both. What goes in the Kobuki's messages (which switch changed, the bitmasks, the counters) is
twin/io/kobuki_msgs.py's, the same code the bags use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from twin.io import kobuki_msgs
from twin.io.bags import JOINTS, POSE_VARIANCE, TWIST_VARIANCE, YAW_RATE_VARIANCE, YAW_VARIANCE
from twin.robot.sensors import ImuReading
from twin.robot.sensors.base import ScanGeometry, ScanReading
from twin.state import Frame, PlanarState, yaw_of_quaternion

ODOMETRY, IMU, LASER_SCAN = "nav_msgs/msg/Odometry", "sensor_msgs/msg/Imu", "sensor_msgs/msg/LaserScan"
TWIST, TF_MESSAGE, JOINT_STATE = "geometry_msgs/msg/Twist", "tf2_msgs/msg/TFMessage", "sensor_msgs/msg/JointState"
CLOCK = "rosgraph_msgs/msg/Clock"


class Kit(Protocol):
    ros1: bool

    def new(self, msgtype: str, **fields):
        """A message of ``msgtype`` (rosbags' name), every field at its default but those given."""

    def stamp(self, seconds: float):
        """A header stamp."""

    def seconds(self, stamp) -> float: ...


def yaw_quaternion(kit: Kit, theta: float):
    return kit.new("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))


def yaw_of(q) -> float:
    return yaw_of_quaternion(q.w, q.x, q.y, q.z)


def _diagonal(variances) -> list[float]:
    return [float(variances[i // 6]) if i % 7 == 0 else 0.0 for i in range(36)]


def odometry(kit: Kit, state: PlanarState, stamp, frame: str, child: str):
    msg = kit.new(ODOMETRY)
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.child_frame_id = child
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(state.x), float(state.y)
    msg.pose.pose.orientation = yaw_quaternion(kit, state.theta)
    msg.pose.covariance = _diagonal(POSE_VARIANCE)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(state.v), float(state.omega)
    msg.twist.covariance = _diagonal(TWIST_VARIANCE)
    return msg


def _transform(kit: Kit, stamp, parent: str, child: str, xyz, quat_xyzw):
    t = kit.new("geometry_msgs/msg/TransformStamped")
    t.header.stamp = stamp
    t.header.frame_id, t.child_frame_id = parent, child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = map(float, xyz)
    x, y, z, w = map(float, quat_xyzw)
    t.transform.rotation = kit.new("geometry_msgs/msg/Quaternion", x=x, y=y, z=z, w=w)
    return t


def transform(kit: Kit, state: PlanarState, stamp, frame: str, child: str):
    half = state.theta / 2
    return kit.new(TF_MESSAGE, transforms=[_transform(kit, stamp, frame, child, (state.x, state.y, 0.0),
                                                      (0.0, 0.0, math.sin(half), math.cos(half)))])


def static_transforms(kit: Kit, frames: list[Frame], stamp):
    """/tf_static: every fixed frame in one message, as tf2's static broadcaster sends them."""
    return kit.new(TF_MESSAGE, transforms=[
        _transform(kit, stamp, f.parent, f.child, f.xyz_m, (f.quat_wxyz[1], f.quat_wxyz[2], f.quat_wxyz[3],
                                                            f.quat_wxyz[0])) for f in frames])


def joint_state(kit: Kit, angles, speeds, torques, stamp):
    msg = kit.new(JOINT_STATE)
    msg.header.stamp = stamp
    msg.name = list(JOINTS)
    msg.position, msg.velocity, msg.effort = ([float(x) for x in v] for v in (angles, speeds, torques))
    return msg


def imu(kit: Kit, theta: float, omega: float, stamp, frame: str):
    msg = kit.new(IMU)
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.orientation = yaw_quaternion(kit, theta)
    msg.orientation_covariance = [1e6, 0.0, 0.0, 0.0, 1e6, 0.0, 0.0, 0.0, YAW_VARIANCE]
    msg.angular_velocity.z = float(omega)
    msg.angular_velocity_covariance = [1e6, 0.0, 0.0, 0.0, 1e6, 0.0, 0.0, 0.0, YAW_RATE_VARIANCE]
    msg.linear_acceleration_covariance = [-1.0] + [0.0] * 8
    return msg


def planar(kit: Kit, msg) -> PlanarState:
    p, t = msg.pose.pose, msg.twist.twist
    return PlanarState(p.position.x, p.position.y, yaw_of(p.orientation), t.linear.x, t.angular.z,
                       kit.seconds(msg.header.stamp))


def twist(kit: Kit, v: float, omega: float):
    msg = kit.new(TWIST)
    msg.linear.x, msg.angular.z = float(v), float(omega)
    return msg


def switch_events(kit: Kit, reading, previous) -> list:
    """The events of a switch sensor's packet: one message per switch that changed since ``previous`` (None:
    before the first packet, every switch off, as the driver starts)."""
    kind = kobuki_msgs.SWITCHES[type(reading)]
    before = None if previous is None else {n: bool(kobuki_msgs.is_on(getattr(previous, n)))
                                            for n in kind.switches}
    found = kobuki_msgs.events(kind, {f: [getattr(reading, f)] for f in reading._fields}, before)
    found.pop("tick")
    typename = kobuki_msgs.msgtype(kind.message, kit.ros1)
    return [kit.new(typename, **{name: int(values[i]) for name, values in found.items()})
            for i in range(len(found["state"]))]


def laser_scan(kit: Kit, reading: ScanReading, geometry: ScanGeometry, stamp):
    """A scan as sensor_msgs/LaserScan in its sensor's frame, stamped when its first ray was cast; +inf stays."""
    msg = kit.new(LASER_SCAN)
    msg.header.stamp = stamp
    msg.header.frame_id = geometry.frame
    msg.angle_min = geometry.angle_min_rad
    msg.angle_max = geometry.angle_min_rad + (geometry.rays - 1) * geometry.angle_increment_rad
    msg.angle_increment = geometry.angle_increment_rad
    msg.time_increment, msg.scan_time = geometry.time_increment_s, geometry.scan_time_s
    msg.range_min, msg.range_max = geometry.range_min_m, geometry.range_max_m
    msg.ranges = np.asarray(reading.ranges_m, dtype=float).tolist()
    return msg


def sensor_state(kit: Kit, readings: list, time_s: float, angles, voltages, torques, drive, stamp):
    """/mobile_base/sensors/core for one packet: the switch readings the twin carries, the twin's time [s] since
    reset (the firmware's millisecond clock), wheel angles [rad], motor voltages [V], wheel torques [N m], each
    (left, right), and the model's DriveParams; encoded as twin/io/kobuki_msgs.py ``core_columns`` encodes a bag's."""
    switches = {type(r): {f: [getattr(r, f)] for f in r._fields} for r in readings}
    columns = kobuki_msgs.core_columns([time_s], switches, [[a] for a in angles], [[v] for v in voltages],
                                       [[q] for q in torques], drive)
    msg = kit.new(kobuki_msgs.msgtype("SensorState", kit.ros1))
    msg.header.stamp = stamp
    arrays = {name: [0] * n for name, n in kobuki_msgs.CORE_ARRAYS.items()}
    for path, values in columns.items():
        if "[" in path:
            name, index = path[:-1].split("[")
            arrays[name][int(index)] = int(values[0])
        else:
            setattr(msg, path, int(values[0]))
    for name, values in arrays.items():
        setattr(msg, name, values)
    return msg


#: The message each kind of sensor reading is published as: a sensor with a new kind of reading adds its
#: message type here (or, a kobuki type, in twin/io/kobuki_msgs.py SWITCHES) and a case to :func:`sensor_messages`.
MESSAGE_TYPES = {PlanarState: ODOMETRY, ImuReading: IMU, ScanReading: LASER_SCAN}


def message_type(reading: type, ros1: bool) -> str:
    """The ROS message type (rosbags' name) a reading of this type is published as."""
    if reading in kobuki_msgs.SWITCHES:
        return kobuki_msgs.msgtype(kobuki_msgs.SWITCHES[reading].message, ros1)
    if reading in MESSAGE_TYPES:
        return MESSAGE_TYPES[reading]
    raise TypeError(f"no ROS message for a {reading.__name__} reading (twin/ros/fill.py MESSAGE_TYPES)")


def sensor_message(kit: Kit, reading, stamp, frame: str, child: str):
    """A sensor's reading as its ROS message (odometry in ``frame`` of ``child``; an IMU in ``child``)."""
    if isinstance(reading, ImuReading):
        return imu(kit, reading.heading_rad, reading.yaw_rate_rad_s, stamp, child)
    if isinstance(reading, PlanarState):
        return odometry(kit, reading, stamp, frame, child)
    raise TypeError(f"no ROS message for a {type(reading).__name__} reading (twin/ros/fill.py MESSAGE_TYPES)")


def sensor_messages(kit: Kit, reading, previous, stamp, frame: str, child: str, *, info=None,
                    time_s: float = 0.0) -> list:
    """What a sensor's packet publishes, given its reading at the packet before (``previous``, None at the first):
    one message for odometry and the IMU; an event per changed switch; a LaserScan only for a new scan, stamped
    ``stamp`` less the scan's age (``time_s``: the twin's time now, the scan's stamp_s on the same clock)."""
    if type(reading) in kobuki_msgs.SWITCHES:
        return switch_events(kit, reading, previous)
    if isinstance(reading, ScanReading):
        if previous is not None and previous.stamp_s == reading.stamp_s:
            return []
        age = max(time_s - reading.stamp_s, 0.0)
        return [laser_scan(kit, reading, info, kit.stamp(kit.seconds(stamp) - age))]
    return [sensor_message(kit, reading, stamp, frame, child)]


@dataclass(frozen=True)
class Names:
    """The frames and the output names of a base node (topics on ROS 1, relative names on ROS 2)."""

    odom_frame: str
    base_frame: str
    publish_tf: bool


class TickMessages:
    """The messages of one tick of a base node, by output: ``tf``, ``joints``, ``truth``, ``core`` and each
    sensor's name; it keeps each sensor's previous reading (events and new scans are what changed since)."""

    def __init__(self, kit: Kit, twin, names: Names):
        self.kit = kit
        self.twin = twin
        self.names = names
        self.previous: dict[str, object] = {}
        self.switches = [s.name for s in twin.sensors.values() if s.reading in kobuki_msgs.SWITCHES]
        """The sensors with the Kobuki's switches: with any of them, the core state is published."""

    def restart(self) -> None:
        """The start or a reset: every switch off before the first packet."""
        self.previous = {}

    def static(self, stamp):
        return static_transforms(self.kit, self.twin.physics.static_frames(footprint_frame=self.names.base_frame),
                                 stamp)

    def __call__(self, stamp) -> list[tuple[str, object]]:
        kit, twin, names = self.kit, self.twin, self.names
        odo, truth, drive = twin.odometry(), twin.ground_truth(), twin.drive_state()
        frame, child = names.odom_frame, names.base_frame
        out = []
        for sensor in twin.sensors.values():
            if sensor.topic:
                reading = twin.read(sensor.name)
                out += [(sensor.name, m) for m in sensor_messages(
                    kit, reading, self.previous.get(sensor.name), stamp, frame, child,
                    info=getattr(sensor, "info", None), time_s=twin.time_s)]
                self.previous[sensor.name] = reading
        if self.switches:
            out.append(("core", sensor_state(
                kit, [twin.read(name) for name in self.switches], twin.time_s, twin.wheel_angles(),
                (drive.voltage_left_V, drive.voltage_right_V), (drive.torque_left_N_m, drive.torque_right_N_m),
                twin.model.drive, stamp)))
        if names.publish_tf:
            out.append(("tf", transform(kit, odo, stamp, frame, child)))
        out.append(("joints", joint_state(kit, twin.wheel_angles(), (drive.wheel_speed_left_rad_s,
                                                                     drive.wheel_speed_right_rad_s),
                                          (drive.torque_left_N_m, drive.torque_right_N_m), stamp)))
        out.append(("truth", odometry(kit, truth, stamp, frame, f"{child}_ground_truth")))
        return out
