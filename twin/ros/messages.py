"""The twin's state as ROS 1 messages, with the Kobuki driver's frames and joint names."""

from __future__ import annotations

import math

from geometry_msgs.msg import Quaternion, TransformStamped, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState
from tf2_msgs.msg import TFMessage

from twin.io.bags import JOINTS, POSE_VARIANCE, TWIST_VARIANCE
from twin.state import PlanarState

#: Imu covariances [rad^2, (rad/s)^2]: yaw and yaw rate observed, roll/pitch and accelerations not (-1:
#: "no estimate", as sensor_msgs/Imu defines it).
YAW_VARIANCE, YAW_RATE_VARIANCE = 1e-4, 1e-4


def yaw_quaternion(theta: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))


def yaw_of(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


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
