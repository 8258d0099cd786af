"""A ROS 2 node spoken over DDS with the cyclonedds binding: what rmw_cyclonedds does for rclcpp, no more.

Read from ros2/rmw_cyclonedds (humble 1.3.4, jazzy 2.2; docs/ros2.md has the details and commits):

- names: a topic ``/odom`` is the DDS topic ``rt/odom``; a service ``/kobuki/step`` is ``rq/kobuki/stepRequest``
  and ``rr/kobuki/stepReply``; types are ``pkg::msg::dds_::Type_`` (twin/ros2/types.py); relative names resolve
  in the node's namespace, ``~/x`` under the node's name, as rcl resolves them;
- XCDR1 only; a participant's USER_DATA ``enclave=/;``; on Jazzy an endpoint's ``typehash=RIHS01_<hex>;``,
  a service's endpoints ``serviceid=<id>;`` first;
- a service request and its reply carry a 16-byte header before the message: the client's 64-bit id and a
  64-bit sequence number, native byte order; the server echoes both, the client keeps the replies to its id;
- ``ros_discovery_info`` (rmw_dds_common/ParticipantEntitiesInfo; reliable, transient-local, depth 1) lists
  the participant's nodes with their readers' and writers' GIDs, which is how ``ros2 node list`` finds a
  node: a GID is the entity's 16-byte DDS GUID, padded with zeros to 24 bytes on Humble.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import os
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from cyclonedds.core import DDSException, Listener, Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as idl
from cyclonedds.idl._main import IdlMeta
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from twin.errors import ConfigError
from twin.ros2 import types
from twin.ros2.graph import GraphOptions, graph_options, resolve  # noqa: F401 - this module's interface
from twin.ros2.types import Distro

DISCOVERY_TOPIC = "ros_discovery_info"
PARTICIPANT_INFO = "rmw_dds_common/msg/ParticipantEntitiesInfo"
#: The GID's storage in bytes (rmw's RMW_GID_STORAGE_SIZE): 24 on Humble, 16 from Iron on.
GID_SIZE = {"humble": 24, "jazzy": 16}


@dataclass(frozen=True)
class QosProfile:
    """The three policies ROS 2 profiles differ in here (liveliness, deadlines and lifespans at their defaults)."""

    depth: int = 10
    reliable: bool = True
    transient_local: bool = False

    def policies(self) -> list:
        return [Policy.Reliability.Reliable(duration(milliseconds=100)) if self.reliable else
                Policy.Reliability.BestEffort, Policy.History.KeepLast(self.depth),
                Policy.Durability.TransientLocal if self.transient_local else Policy.Durability.Volatile,
                Policy.DataRepresentation(use_cdrv0_representation=True)]


#: rclcpp's profiles (rmw/qos_profiles.h, rclcpp/qos.hpp): the default, SensorDataQoS, tf2's static broadcaster.
DEFAULT = QosProfile(10)
SENSOR_DATA = QosProfile(5, reliable=False)
STATIC = QosProfile(1, transient_local=True)
SERVICES = QosProfile(10)


@functools.cache
def wire_class(distro: Distro, msgtype: str) -> type[IdlStruct]:
    """A service's request or reply as rmw_cyclonedds puts it on the wire: the 16-byte header, then the fields."""
    body = types.idl_class(distro, msgtype)
    name = f"Wire{body.__name__}"
    namespace = IdlMeta.__prepare__(name, (IdlStruct,), typename=body.__idl_typename__)
    namespace["__annotations__"].update({"client_id": idl.uint64, "sequence": idl.int64})
    namespace["client_id"] = 0
    namespace["sequence"] = 0
    for field in dataclasses.fields(body):
        namespace["__annotations__"][field.name] = body.__annotations__[field.name]
        namespace[field.name] = dataclasses.field(default_factory=field.default_factory)
    return dataclasses.dataclass(IdlMeta(name, (IdlStruct,), namespace))


def _body(distro: Distro, msgtype: str, wire) -> object:
    body = types.idl_class(distro, msgtype)
    return body(**{f.name: getattr(wire, f.name) for f in dataclasses.fields(body)})


def _wire(distro: Distro, msgtype: str, message, client_id: int, sequence: int):
    fields = {f.name: getattr(message, f.name) for f in dataclasses.fields(message)}
    return wire_class(distro, msgtype)(client_id=client_id, sequence=sequence, **fields)


class _Callback(Listener):
    def __init__(self, handle: Callable):
        super().__init__()
        self._handle = handle

    def on_data_available(self, reader) -> None:
        for sample in reader.take(64):
            if sample.sample_info.valid_data:  # not a writer's disposal or unregistration
                self._handle(sample)


#: How long [s] a service waits for the client's reply reader before it answers (rmw_cyclonedds: 100 ms).
REPLY_READER_WAIT_S = 0.1


def _client_id(endpoint) -> str | None:
    data = endpoint.qos[Policy.Userdata] if endpoint is not None else None
    for pair in (data.data.decode(errors="replace").split(";") if data is not None else ()):
        key, _, value = pair.partition("=")
        if key == "clientid":
            return value
    return None


def _await_reply_reader(requests: DataReader, replies: DataWriter, handle: int) -> None:
    """As rmw_send_response: a request from a client that names itself (``clientid`` in its USER_DATA) is answered
    once a reply reader with the same id is matched, or after REPLY_READER_WAIT_S; a client without an id at
    once. A reply written before the client's reader matched would be lost (reliable but volatile)."""
    wanted = _client_id(requests.get_matched_publication_data(handle))
    if wanted is None:
        return
    deadline = time.monotonic() + REPLY_READER_WAIT_S
    while time.monotonic() < deadline:
        if any(_client_id(replies.get_matched_subscription_data(h)) == wanted
               for h in replies.get_matched_subscriptions()):
            return
        time.sleep(0.01)


class Node:
    """One ROS 2 node in its own DDS participant, announced on ``ros_discovery_info``."""

    _ids = itertools.count(1)

    def __init__(self, name: str, options: GraphOptions):
        self.name = name
        self.options = options
        self.distro = options.distro
        try:
            self.participant = DomainParticipant(options.domain_id, qos=Qos(Policy.Userdata(b"enclave=/;")))
        except DDSException as exc:
            uri = os.environ.get("CYCLONEDDS_URI")
            raise ConfigError(f"DDS domain {options.domain_id}: cannot join it ({exc})"
                              + (f"; check CYCLONEDDS_URI={uri}" if uri else "")) from None
        self._topics: dict[str, Topic] = {}
        self._readers: list = []
        self._writers: list = []
        self._lock = threading.Lock()
        info = types.idl_class(self.distro, PARTICIPANT_INFO)
        self._discovery = DataWriter(self.participant, Topic(self.participant, DISCOVERY_TOPIC, info), qos=Qos(
            *QosProfile(1, transient_local=True).policies(), *self._user_data(PARTICIPANT_INFO)))
        self._service_ids = itertools.count(1)
        self._announce()

    # ------------------------------------------------------------ names and entities
    def resolve(self, name: str) -> str:
        return resolve(name, self.options.namespace, self.name)

    def _topic(self, dds_name: str, data_type) -> Topic:
        key = f"{dds_name}|{data_type.__idl_typename__}"
        if key not in self._topics:
            self._topics[key] = Topic(self.participant, dds_name, data_type)
        return self._topics[key]

    def _user_data(self, msgtype: str, prefix: str = "") -> list:
        digest = types.type_hash(self.distro, msgtype)
        text = prefix + (f"typehash={digest};" if digest else "")
        return [Policy.Userdata(text.encode())] if text else []

    def gid(self, entity) -> bytes:
        return entity.get_guid().bytes.ljust(GID_SIZE[self.distro], b"\0")

    def _announce(self) -> None:
        """Publish the participant's node and its endpoints (the whole list, each time it changes)."""
        T = functools.partial(types.new, self.distro)
        gid = functools.partial(lambda e: T("rmw_dds_common/msg/Gid", data=list(self.gid(e))))
        with self._lock:
            node = T("rmw_dds_common/msg/NodeEntitiesInfo", node_namespace=self.options.namespace,
                     node_name=self.name, reader_gid_seq=[gid(r) for r in self._readers],
                     writer_gid_seq=[gid(w) for w in self._writers])
        self._discovery.write(T(PARTICIPANT_INFO, gid=gid(self.participant), node_entities_info_seq=[node]))

    def publisher(self, name: str, msgtype: str, qos: QosProfile = DEFAULT) -> DataWriter:
        data_type = types.idl_class(self.distro, msgtype)
        writer = DataWriter(self.participant, self._topic("rt" + self.resolve(name), data_type),
                            qos=Qos(*qos.policies(), *self._user_data(msgtype)))
        self._writers.append(writer)
        self._announce()
        return writer

    def subscription(self, name: str, msgtype: str, callback: Callable, qos: QosProfile = DEFAULT) -> DataReader:
        """``callback(message)`` on DDS's thread for each message; its ``sample_info.publication_handle`` names
        the publisher."""
        data_type = types.idl_class(self.distro, msgtype)
        reader = DataReader(self.participant, self._topic("rt" + self.resolve(name), data_type),
                            qos=Qos(*qos.policies(), *self._user_data(msgtype)), listener=_Callback(callback))
        self._readers.append(reader)
        self._announce()
        return reader

    def _service_id(self) -> str:
        """rmw_cyclonedds' client/service id: the participant's GUID prefix and a counter, as dotted hex."""
        raw = self.participant.get_guid().bytes[:12] + struct.pack(">I", next(self._service_ids))
        return f"{raw[0]:2x}" + "".join(f".{b:x}" for b in raw[1:])  # std::setw(2), no fill: a space

    def service(self, name: str, srvtype: str, handler: Callable) -> None:
        """Serve ``srvtype`` (``std_srvs/srv/Empty``): ``handler(request) -> response`` on DDS's thread."""
        fq = self.resolve(name)
        request_type, response_type = f"{srvtype}_Request", f"{srvtype}_Response"
        sid = f"serviceid={self._service_id()};"
        replies = DataWriter(self.participant, self._topic(f"rr{fq}Reply", wire_class(self.distro, response_type)),
                             qos=Qos(*SERVICES.policies(), *self._user_data(response_type, sid)))

        def serve(wire) -> None:
            response = handler(_body(self.distro, request_type, wire))
            _await_reply_reader(requests, replies, wire.sample_info.publication_handle)
            replies.write(_wire(self.distro, response_type, response, wire.client_id, wire.sequence))

        requests = DataReader(self.participant, self._topic(f"rq{fq}Request", wire_class(self.distro, request_type)),
                              qos=Qos(*SERVICES.policies(), *self._user_data(request_type, sid)),
                              listener=_Callback(serve))
        self._readers.append(requests)
        self._writers.append(replies)
        self._announce()

    def client(self, name: str, srvtype: str) -> Client:
        return Client(self, self.resolve(name), srvtype)

    def close(self) -> None:
        self.participant = None
        self._discovery = None
        self._readers.clear()
        self._writers.clear()


class Client:
    """A service client as rclcpp's: requests with its own id, the replies to that id kept."""

    def __init__(self, node: Node, fq: str, srvtype: str):
        self.node = node
        distro = node.distro
        self._request_type, self._response_type = f"{srvtype}_Request", f"{srvtype}_Response"
        cid = f"clientid={node._service_id()};"
        self._writer = DataWriter(node.participant, node._topic(f"rq{fq}Request",
                                                                wire_class(distro, self._request_type)),
                                  qos=Qos(*SERVICES.policies(), *node._user_data(self._request_type, cid)))
        self._id = int.from_bytes(self._writer.get_guid().bytes[8:], "little")
        self._replies: dict[int, object] = {}
        self._arrived = threading.Condition()
        reply_topic = node._topic(f"rr{fq}Reply", wire_class(distro, self._response_type))
        self._reader = DataReader(node.participant, reply_topic,
                                  qos=Qos(*SERVICES.policies(), *node._user_data(self._response_type, cid)),
                                  listener=_Callback(self._on_reply))
        node._writers.append(self._writer)
        node._readers.append(self._reader)
        node._announce()
        self._sequence = itertools.count(1)

    def _on_reply(self, wire) -> None:
        if wire.client_id != self._id:
            return  # another client's
        with self._arrived:
            self._replies[wire.sequence] = _body(self.node.distro, self._response_type, wire)
            self._arrived.notify_all()

    def ready(self) -> bool:
        """The service's request reader and reply writer are matched (what rclcpp's wait_for_service waits for)."""
        return bool(self._writer.get_matched_subscriptions()) and bool(self._reader.get_matched_publications())

    def call(self, request=None, timeout_s: float = 10.0, **fields):
        """Send a request (``request``, or one made of ``fields``) and wait for its reply."""
        distro = self.node.distro
        message = request if request is not None else types.new(distro, self._request_type, **fields)
        sequence = next(self._sequence)
        self._writer.write(_wire(distro, self._request_type, message, self._id, sequence))
        with self._arrived:
            if not self._arrived.wait_for(lambda: sequence in self._replies, timeout_s):
                raise TimeoutError(f"no reply from {self._request_type} within {timeout_s:g} s")
            return self._replies.pop(sequence)
