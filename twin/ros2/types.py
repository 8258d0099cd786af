"""ROS 2 message types as DDS types, made from their ROS 2 definitions, never typed out again.

rosbags' typestores carry the standard types of each distribution (Humble, Jazzy) as parsed .msg/.idl
definitions; kobuki_ros_interfaces' messages and the twin's own service types are registered into them from
the .msg/.srv text in twin/io/msg/. From a type's field definitions this module makes the ``cyclonedds``
IdlStruct whose XCDR1 bytes are the ones a ROS 2 node with rmw_cyclonedds sends: the DDS type name
``pkg::msg::dds_::Type_`` (rmw_cyclonedds' mangling), ROS 2's IDL mapping (a .msg ``char`` is a uint8, a
``byte`` an octet, an empty message carries rosidl's ``structure_needs_at_least_one_member``), and a default for
every field, so a message can be filled field by field as a genpy one is. The RIHS01 type hash (rosbags'
``hash_rihs01``) is what a Jazzy node puts in USER_DATA; Humble has none.

tests/test_ros2.py checks each type the twin sends byte for byte against rosbags' own CDR serialiser.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as idl
from cyclonedds.idl._main import IdlMeta
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype

from twin.errors import ConfigError
from twin.io import kobuki_msgs
from twin.ros2.graph import DISTROS, Distro

STORES = {"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY}
#: Distributions whose nodes put a type hash in USER_DATA (REP 2011, from Iron on).
HASHED = frozenset({"jazzy"})
SRV_FOLDER = Path(__file__).resolve().parents[1] / "io" / "msg"
#: The service types the twin serves: std_srvs' (the ROS 2 definitions, std_srvs 4.x) and its own step service.
SERVICES = {"std_srvs/srv/Empty": "---\n", "std_srvs/srv/Trigger": "---\nbool success\nstring message\n"}
#: Base types of a .msg and the IDL type each maps to in ROS 2 (rosidl_adapter's mapping).
BASE = {"bool": bool, "byte": idl.byte, "octet": idl.byte, "char": idl.uint8, "int8": idl.int8, "uint8": idl.uint8,
        "int16": idl.int16, "uint16": idl.uint16, "int32": idl.int32, "uint32": idl.uint32, "int64": idl.int64,
        "uint64": idl.uint64, "float32": idl.float32, "float64": idl.float64, "string": str}
DEFAULTS = {bool: False, str: ""}
PLACEHOLDER = "structure_needs_at_least_one_member"


__all__ = ["DISTROS", "Distro", "dds_type_name", "idl_class", "new", "type_hash", "typestore"]


def check_distro(distro: str) -> Distro:
    if distro not in DISTROS:
        raise ConfigError(f"distro: {distro!r} is not one of {', '.join(DISTROS)}")
    return distro  # type: ignore[return-value]


def srv_halves(text: str) -> tuple[str, str]:
    request, sep, response = text.partition("\n---")
    if not sep and not text.startswith("---"):
        raise ValueError("a .srv needs its '---' line")
    if text.startswith("---"):
        request, response = "", text[3:]
    return request, response.lstrip("-").lstrip("\n")


def service_texts() -> dict[str, str]:
    """Every service the twin serves: std_srvs' and twin/io/msg/twin_msgs/*.srv, by ROS 2 name."""
    out = dict(SERVICES)
    for path in sorted((SRV_FOLDER / "twin_msgs").glob("*.srv")):
        out[f"twin_msgs/srv/{path.stem}"] = path.read_text()
    return out


@functools.cache
def typestore(distro: Distro):
    """rosbags' store of ``distro`` with the Kobuki's messages and the request/response halves of the services."""
    store = get_typestore(STORES[check_distro(distro)])
    store.register(kobuki_msgs.types(False))
    for name, text in service_texts().items():
        request, response = srv_halves(text)
        for half, text_ in ((f"{name}_Request", request), (f"{name}_Response", response)):
            # rosbags files a type it parses under pkg/msg/...: a service's halves keep their pkg/srv/ name
            (parsed,) = get_types_from_msg(text_, half).values()
            store.register({half: parsed})
    return store


def dds_type_name(msgtype: str) -> str:
    """``geometry_msgs/msg/Twist`` -> ``geometry_msgs::msg::dds_::Twist_`` (rmw_cyclonedds' names)."""
    package, kind, name = msgtype.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def _field_type(distro: Distro, node) -> tuple[object, object]:
    """The IDL annotation of a field and a factory for its default."""
    kind, detail = node
    if kind == Nodetype.BASE:
        name, bound = detail
        if name == "string" and bound:
            return idl.bounded_str[bound], str
        py = BASE[name]
        value = DEFAULTS.get(py, 0.0 if name.startswith("float") else 0)
        return py, (lambda value=value: value)
    if kind == Nodetype.NAME:
        cls = idl_class(distro, detail)
        return cls, cls
    inner, size = detail
    element, make = _field_type(distro, inner)
    if kind == Nodetype.ARRAY:
        return idl.array[element, size], (lambda: [make() for _ in range(size)])
    return (idl.sequence[element, size] if size else idl.sequence[element]), list


@functools.cache
def idl_class(distro: Distro, msgtype: str) -> type[IdlStruct]:
    """The cyclonedds struct of a ROS 2 type (``pkg/msg/Name``, or a service's ``pkg/srv/Name_Request``)."""
    store = typestore(distro)
    if msgtype not in store.fielddefs:
        raise ConfigError(f"{msgtype}: no such type in the {distro} typestore")
    _, fields = store.fielddefs[msgtype]
    if not fields:  # rosidl gives an empty message one octet, and so must the wire
        fields = [(PLACEHOLDER, (Nodetype.BASE, ("uint8", 0)))]
    name = msgtype.rsplit("/", 1)[1]
    namespace = IdlMeta.__prepare__(name, (IdlStruct,), typename=dds_type_name(msgtype))
    for field_name, node in fields:
        annotation, factory = _field_type(distro, node)
        namespace["__annotations__"][field_name] = annotation
        namespace[field_name] = dataclasses.field(default_factory=factory)
    return dataclasses.dataclass(IdlMeta(name, (IdlStruct,), namespace))


def new(distro: Distro, msgtype: str, **fields):
    """A message of ``msgtype`` with every field at its default but those given."""
    return idl_class(distro, msgtype)(**fields)


@functools.cache
def type_hash(distro: Distro, msgtype: str) -> str | None:
    """The RIHS01 hash a node of ``distro`` advertises for ``msgtype`` (None where the distro has none)."""
    if distro not in HASHED:
        return None
    return typestore(distro).hash_rihs01(msgtype)


def to_rosbags(distro: Distro, sample):
    """A cyclonedds sample as rosbags' message of the same type (for checks against rosbags' serialiser)."""
    import numpy as np

    store = typestore(distro)

    def convert(msgtype: str, value):
        cls = store.types[msgtype]
        _, fields = store.fielddefs[msgtype]
        kwargs = {}
        for name, (kind, detail) in fields:
            item = getattr(value, name)
            if kind == Nodetype.NAME:
                kwargs[name] = convert(detail, item)
            elif kind == Nodetype.BASE:
                kwargs[name] = item
            else:
                inner, _ = detail
                if inner[0] == Nodetype.NAME:
                    kwargs[name] = [convert(inner[1], x) for x in item]
                elif inner[1][0] == "string":
                    kwargs[name] = list(item)
                else:
                    kwargs[name] = np.asarray(item, dtype=_NUMPY[inner[1][0]])
        return cls(**kwargs)

    return convert(_msgtype_of(sample), sample)


_NUMPY = {"bool": bool, "byte": "uint8", "octet": "uint8", "char": "uint8", "int8": "int8", "uint8": "uint8",
          "int16": "int16", "uint16": "uint16", "int32": "int32", "uint32": "uint32", "int64": "int64",
          "uint64": "uint64", "float32": "float32", "float64": "float64"}


def _msgtype_of(sample) -> str:
    package, kind, _, name = type(sample).__idl_typename__.split("::")
    return f"{package}/{kind}/{name[:-1]}"

