"""Where a ROS 2 node lives: its DDS domain, namespace and distribution, and ROS 2's name resolution.
No DDS here (the CLI checks a user's options with it before the cyclonedds binding is looked for)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Literal, get_args

from twin.errors import ConfigError, ParameterError

Distro = Literal["humble", "jazzy"]
DISTROS: tuple[str, ...] = get_args(Distro)
MAX_DOMAIN_ID = 232


@dataclass(frozen=True)
class GraphOptions:
    domain_id: int = 0
    namespace: str = "/"
    distro: Distro = "jazzy"


def graph_options(domain_id: int | None = None, namespace: str = "", distro: str = "jazzy") -> GraphOptions:
    """The graph a node joins: ``domain_id`` (None: ROS_DOMAIN_ID, else 0), a namespace ("" or "/": the root)."""
    if domain_id is None:
        raw = os.environ.get("ROS_DOMAIN_ID", "").strip()
        try:
            domain_id = int(raw) if raw else 0
        except ValueError:
            raise ConfigError(f"ROS_DOMAIN_ID: {raw!r} is not an integer") from None
        if not 0 <= domain_id <= MAX_DOMAIN_ID:
            raise ConfigError(f"ROS_DOMAIN_ID: {domain_id} is not within 0 to {MAX_DOMAIN_ID}")
    given, namespace = namespace, "/" + namespace.strip("/") if namespace.strip("/") else "/"
    for part in namespace.strip("/").split("/") if namespace != "/" else ():
        if not part or not (part[0].isalpha() or part[0] == "_") or not all(c.isalnum() or c == "_" for c in part):
            raise ParameterError("namespace", f"{given!r} is not a ROS 2 namespace (letters, digits and _, "
                                              f"each part starting with a letter or _)")
    if distro not in DISTROS:
        raise ParameterError("distro", f"{distro!r} is not one of {', '.join(DISTROS)}")
    return GraphOptions(domain_id, namespace, distro)


def resolve(name: str, namespace: str, node: str) -> str:
    """A ROS 2 name made absolute, as rcl does: ``/x`` stays, ``~/x`` is under the node, ``x`` in the namespace."""
    if name.startswith("/"):
        return name
    base = namespace.rstrip("/")
    if name.startswith("~"):
        return f"{base}/{node}{name[1:]}" if name != "~" else f"{base}/{node}"
    return f"{base}/{name}"
