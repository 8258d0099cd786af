"""ROS: the twin as a drop-in for the Kobuki base, and the paper's controller as a node.

Transport-free (ROS 1 and ROS 2 both run them; no rospy, no DDS):

- ``session``: the base's loop: pacing, lock-step, pause / step / reset / reset_odometry;
- ``tracker``: the controller node's loop, the paper's controllers on received odometry;
- ``fill``: the twin's state as ROS messages, for a kit of either ROS's message classes.

ROS 1 (rospy, which exists only for Debian's own /usr/bin/python3, README "ROS 1"; ``runtime.require_rospy`` says
so in one line where it is missing):

- ``messages``: ROS 1's kit (genpy classes, rospy stamps);
- ``base``: ``twin ros base``, the ``mobile_base`` node that stands where kobuki_node stands;
- ``controller``: ``twin ros controller``, for the twin or a real robot.

ROS 2 is ``twin.ros2``. May import everything below it: the core, ``twin.reduced``, ``twin.control``,
``twin.robot``, ``twin.io`` and ``twin.studies``.
"""
