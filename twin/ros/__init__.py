"""ROS 1: the twin as a drop-in for the Kobuki base on a live ROS master, and the paper's controller as a node.

- ``messages``: the twin's state as ROS messages (nav_msgs/Odometry, TF, JointState, Imu);
- ``base``: ``twin ros base``, the ``mobile_base`` node that stands where kobuki_node stands;
- ``controller``: ``twin ros controller``, the paper's controller stack as a node, for the twin or a real robot.

rospy exists only for Debian's own /usr/bin/python3 (README, "ROS 1"); ``require_rospy`` says so in one line
where it is missing. May import everything below it: the core, ``twin.reduced``, ``twin.control``,
``twin.robot``, ``twin.io`` and ``twin.studies``.
"""
