"""Finding rospy and the master, with one-line errors where either is missing."""

from __future__ import annotations

import os
import time

from twin.errors import ConfigError

#: The Debian packages `twin ros` needs: rospy and the master, the message packages the nodes import, std_srvs for
#: the base's services, rostopic and rosbag (the tests), and python3-venv for the venv over them. README's "ROS 1",
#: docs/ros.md and .ci/run install this list; tests/test_snippets.py holds them to it.
DEBIAN_PACKAGES = ("python3-rospy", "python3-rosmaster", "python3-rostopic", "python3-rosbag", "python3-geometry-msgs",
                   "python3-nav-msgs", "python3-sensor-msgs", "python3-tf2-msgs", "python3-std-srvs", "ros-core",
                   "python3-venv")
INSTALL = (f"apt-get install {' '.join(DEBIAN_PACKAGES)}, then run twin from a "
           "'/usr/bin/python3 -m venv --system-site-packages' venv (README, ROS 1)")


def require_rospy():
    try:
        import rospy  # noqa: F401 - the import is the check
        import std_srvs  # noqa: F401 - the base's services
    except ImportError:
        raise ConfigError(f"rospy cannot be imported by this Python: {INSTALL}") from None
    return rospy


def wait_for_master(timeout_s: float = 3.0) -> str:
    """The master's URI, once it answers; a ConfigError naming ROS_MASTER_URI when it does not in time."""
    import rosgraph

    uri = os.environ.get("ROS_MASTER_URI", "http://localhost:11311")
    deadline = time.monotonic() + timeout_s
    while True:
        if rosgraph.is_master_online(uri):
            return uri
        if time.monotonic() > deadline:
            raise ConfigError(f"no ROS master answers at ROS_MASTER_URI={uri} (start one with roscore, or set "
                              f"ROS_MASTER_URI)")
        time.sleep(0.1)
