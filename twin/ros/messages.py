"""ROS 1's message kit: twin/ros/fill.py's builders with genpy classes, and rospy's stamps.

The standard types are Debian's packaged classes, looked up by name (roslib). The Kobuki's own messages
(kobuki_msgs) are not packaged by Debian: their classes are generated here at run time by genpy, from the
package's .msg text as twin/io/kobuki_msgs.py holds it (the full definition, as rosbag stores it), so their md5
sums are those of kobuki_node's.
"""

from __future__ import annotations

import functools

import genpy.dynamic
import roslib.message
import rospy

from twin.io import kobuki_msgs
from twin.io.bags import message_definition
from twin.ros import fill
from twin.ros.fill import yaw_of  # noqa: F401 - part of this module's interface


@functools.cache
def kobuki_class(name: str) -> type:
    """The genpy class of one of kobuki_msgs' types (twin/io/kobuki_msgs.py MESSAGES), made from its definition;
    its md5 sum is checked against rosbags' of the same text, so the bags and the live base agree."""
    text, md5 = message_definition(kobuki_msgs.msgtype(name, True), True)
    datatype = f"{kobuki_msgs.PACKAGES[True]}/{name}"
    cls = genpy.dynamic.generate_dynamic(datatype, text)[datatype]
    if cls._md5sum != md5:
        raise RuntimeError(f"{datatype}: genpy's md5 {cls._md5sum} is not rosbags' {md5} for the same definition")
    return cls


@functools.cache
def message_class(msgtype: str) -> type:
    """The genpy class of a type by rosbags' name (``nav_msgs/msg/Odometry``)."""
    package, _, name = msgtype.split("/")
    if package == kobuki_msgs.PACKAGES[True]:
        return kobuki_class(name)
    cls = roslib.message.get_message_class(f"{package}/{name}")
    if cls is None:
        raise RuntimeError(f"{package}/{name}: no such ROS 1 message class (is its Debian package installed?)")
    return cls


def stamp(seconds: float):
    """A rospy Time to the nearest nanosecond (``rospy.Time.from_sec`` truncates: 0.06 s becomes 0.059999999)."""
    return rospy.Time(*divmod(int(round(seconds * 1e9)), 1_000_000_000))


class Ros1Kit:
    ros1 = True

    def new(self, msgtype: str, **fields):
        return message_class(msgtype)(**fields)

    def stamp(self, seconds: float):
        return stamp(seconds)

    def seconds(self, stamp) -> float:
        return stamp.to_sec()


KIT = Ros1Kit()


def message_type(reading: type) -> type:
    """The ROS 1 message class a reading of this type is published as."""
    return message_class(fill.message_type(reading, True))


odometry = functools.partial(fill.odometry, KIT)
transform = functools.partial(fill.transform, KIT)
static_transforms = functools.partial(fill.static_transforms, KIT)
joint_state = functools.partial(fill.joint_state, KIT)
imu = functools.partial(fill.imu, KIT)
planar = functools.partial(fill.planar, KIT)
twist = functools.partial(fill.twist, KIT)
switch_events = functools.partial(fill.switch_events, KIT)
laser_scan = functools.partial(fill.laser_scan, KIT)
sensor_state = functools.partial(fill.sensor_state, KIT)
sensor_messages = functools.partial(fill.sensor_messages, KIT)
