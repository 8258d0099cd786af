"""ROS 2 over DDS: the twin as kobuki_ros's node and the paper's controller as a ROS 2 node, with no ROS 2 install.

- ``graph``: where a node lives (domain, namespace, distribution) and ROS 2's name resolution; no DDS;
- ``types``: ROS 2 message types as cyclonedds structs, made from rosbags' typestores and the .msg/.srv files;
- ``dds``: a node over DDS as rmw_cyclonedds makes one (names, QoS, USER_DATA, services, ros_discovery_info);
- ``messages``: ROS 2's kit for twin/ros/fill.py's builders;
- ``base``: ``twin ros2 base``; ``controller``: ``twin ros2 controller``; ``runtime``: the binding's one-line error.

The cyclonedds binding is the ``ros2`` extra; nothing outside this folder and the ``twin ros2`` commands imports
it. May import everything below it, ``twin.ros``'s transport-free parts (``session``, ``tracker``, ``fill``)
included.
"""
