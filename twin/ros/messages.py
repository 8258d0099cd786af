"""The twin's state as ROS 1 messages, with the Kobuki driver's frames and joint names."""

from __future__ import annotations

import math

from geometry_msgs.msg import Quaternion, TransformStamped, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState
from tf2_msgs.msg import TFMessage

from twin.io.bags import JOINTS, POSE_VARIANCE, TWIST_VARIANCE, YAW_RATE_VARIANCE, YAW_VARIANCE
from twin.robot.sensors import ImuReading
from twin.state import PlanarState, yaw_of_quaternion


def yaw_quaternion(theta: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))


def yaw_of(q) -> float:
    return yaw_of_quaternion(q.w, q.x, q.y, q.z)


def odometry(state: PlanarState, stamp, frame: str, child: str) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.child_frame_id = child
    msg.pose.pose.position.x, msg.pose.pose.position.y = state.x, state.y
    msg.pose.pose.orientation = yaw_quaternion(state.theta)
    msg.pose.covariance = [POSE_VARIANCE[i // 6] if i % 7 == 0 else 0.0 for i in range(36)]
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = state.v, state.omega
    msg.twist.covariance = [TWIST_VARIANCE[i // 6] if i % 7 == 0 else 0.0 for i in range(36)]
    return msg


def transform(state: PlanarState, stamp, frame: str, child: str) -> TFMessage:
    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id = frame
    t.child_frame_id = child
    t.transform.translation.x, t.transform.translation.y = state.x, state.y
    t.transform.rotation = yaw_quaternion(state.theta)
    return TFMessage(transforms=[t])


def joint_state(angles, speeds, torques, stamp) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(JOINTS)
    msg.position, msg.velocity, msg.effort = list(angles), list(speeds), list(torques)
    return msg


def imu(theta: float, omega: float, stamp, frame: str) -> Imu:
    msg = Imu()
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.orientation = yaw_quaternion(theta)
    msg.orientation_covariance = [1e6, 0, 0, 0, 1e6, 0, 0, 0, YAW_VARIANCE]
    msg.angular_velocity.z = omega
    msg.angular_velocity_covariance = [1e6, 0, 0, 0, 1e6, 0, 0, 0, YAW_RATE_VARIANCE]
    msg.linear_acceleration_covariance = [-1.0] + [0.0] * 8
    return msg


def planar(msg: Odometry) -> PlanarState:
    p, t = msg.pose.pose, msg.twist.twist
    return PlanarState(p.position.x, p.position.y, yaw_of(p.orientation), t.linear.x, t.angular.z,
                       msg.header.stamp.to_sec())


def twist(v: float, omega: float) -> Twist:
    msg = Twist()
    msg.linear.x, msg.angular.z = v, omega
    return msg


#: The message each kind of sensor reading is published as: a sensor with a new kind of reading adds its
#: message type here and a case to :func:`sensor_message`.
MESSAGE_TYPES = {PlanarState: Odometry, ImuReading: Imu}


def sensor_message(reading, stamp, frame: str, child: str):
    """A sensor's reading as its ROS message (odometry in ``frame`` of ``child``; an IMU in ``child``)."""
    if isinstance(reading, ImuReading):
        return imu(reading.heading_rad, reading.yaw_rate_rad_s, stamp, child)
    if isinstance(reading, PlanarState):
        return odometry(reading, stamp, frame, child)
    raise TypeError(f"no ROS message for a {type(reading).__name__} reading (twin/ros/messages.py MESSAGE_TYPES)")
