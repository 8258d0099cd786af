"""ROS 2 over DDS (twin/ros2/): the wire format against rosbags' serialiser, and ``twin ros2 base`` and
``twin ros2 controller`` seen and driven by a second process speaking plain DDS, as a ROS 2 node would.

No ROS 2 runtime exists on these machines (docs/ros2.md); what is checked here is what a ROS 2 node's
rmw_cyclonedds puts on the wire: rosbags (independent of Cyclone) serialises every message the twin sends to the
same bytes, for Humble and Jazzy; the DDS endpoints have ROS 2's topic and type names, QoS and USER_DATA, read
from DDS's own discovery data; a peer commands the base and reads its odometry with raw cyclonedds readers and
writers (not twin/ros2/dds.py's node).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_one_line_error

from twin.ros2.runtime import INSTALL

try:
    import cyclonedds  # noqa: F401
except ImportError:
    pytest.skip(f"cyclonedds is not importable: {INSTALL}; CI does", allow_module_level=True)

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsParticipant, BuiltinTopicDcpsPublication
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from twin.io.scenario import load_scenario
from twin.robot.sensors.base import BumperReading, CliffReading, WheelDropReading
from twin.ros import fill
from twin.ros.session import base_from_scenario
from twin.ros2 import dds, types
from twin.ros2.base import BaseNode
from twin.ros2.messages import Ros2Kit

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
DT_S = 0.002


def _domain() -> int:
    """A domain of its own for each test, so runs beside each other (and other users of DDS) never meet."""
    return 100 + (os.getpid() + int(time.monotonic() * 1000)) % 100


# ------------------------------------------------------------------ the wire, without DDS
def _messages_of_a_base(distro: str) -> dict[str, list]:
    """Every message a base with every sensor sends, by DDS type: from a twin of room_walker (bumpers, cliffs,
    wheel drops, a scan), its writers' types as the base creates them."""
    scenario = load_scenario(SCENARIOS / "room_walker.yaml")
    twin, pose = base_from_scenario(scenario, None)
    twin.reset(*pose)
    kit = Ros2Kit(distro)
    ticks = fill.TickMessages(kit, twin, fill.Names("odom", "base_footprint", True))
    stamp = kit.stamp(12.345678901)
    out: dict[str, list] = {}
    for _, msg in [("static", ticks.static(stamp)), *ticks(stamp)]:
        out.setdefault(type(msg).__idl_typename__, []).append(msg)
    events = [*fill.switch_events(kit, BumperReading(1.0, 0.0, 1.0), None),
              *fill.switch_events(kit, CliffReading(0.0, 1.0, 0.0, 100.0, 2000.0, 300.4), None),
              *fill.switch_events(kit, WheelDropReading(1.0, 0.0), None)]
    for msg in [*events, kit.new(fill.CLOCK, clock=stamp), fill.twist(kit, 0.25, -0.5),
                types.new(distro, "std_msgs/msg/Empty")]:
        out.setdefault(type(msg).__idl_typename__, []).append(msg)
    gid = types.new(distro, "rmw_dds_common/msg/Gid", data=list(range(dds.GID_SIZE[distro])))
    node = types.new(distro, "rmw_dds_common/msg/NodeEntitiesInfo", node_namespace="/", node_name="kobuki",
                     reader_gid_seq=[gid, gid], writer_gid_seq=[gid])
    info = types.new(distro, dds.PARTICIPANT_INFO, gid=gid, node_entities_info_seq=[node])
    out.setdefault(type(info).__idl_typename__, []).append(info)
    for srv in ("std_srvs/srv/Empty", "twin_msgs/srv/Step"):
        for half in ("_Request", "_Response"):
            msg = types.new(distro, srv + half)
            out.setdefault(type(msg).__idl_typename__, []).append(msg)
    return out


@pytest.mark.parametrize("distro", types.DISTROS)
def test_every_message_the_base_sends_is_rosbags_cdr(distro):
    store = types.typestore(distro)
    sent = _messages_of_a_base(distro)
    base = BaseNode(base_from_scenario(load_scenario(SCENARIOS / "room_walker.yaml"), None)[0],
                    graph=dds.GraphOptions(_domain(), "/", distro))
    node = base.open()
    try:
        written = {w.topic.data_type.__idl_typename__ for w in [*node._writers, node._discovery]}
    finally:
        node.close()
    assert written - set(sent) == set(), "a writer's type is not covered here"
    assert len(sent) >= 14
    for typename, messages in sent.items():
        for msg in messages:
            msgtype = types._msgtype_of(msg)
            ours = msg.serialize()
            theirs = bytes(store.serialize_cdr(types.to_rosbags(distro, msg), msgtype))
            assert ours == theirs, typename
            assert ours[:4] == b"\x00\x01\x00\x00"  # CDR, little endian, XCDR1
            back = store.deserialize_cdr(ours, msgtype)
            assert bytes(store.serialize_cdr(back, msgtype)) == ours
    odom = sent["nav_msgs::msg::dds_::Odometry_"][0]
    back = store.deserialize_cdr(odom.serialize(), "nav_msgs/msg/Odometry")
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (12, 345678901)
    assert back.header.frame_id == "odom" and back.child_frame_id == "base_footprint"


def test_type_names_and_hashes_are_ros2s():
    # the hashes measured with rosbags' hash_rihs01 (../shared/reference/ros2-and-sensors.md)
    assert types.dds_type_name("geometry_msgs/msg/Twist") == "geometry_msgs::msg::dds_::Twist_"
    twist = types.type_hash("jazzy", "geometry_msgs/msg/Twist")
    odom = types.type_hash("jazzy", "nav_msgs/msg/Odometry")
    assert twist.startswith("RIHS01_9c45bf16") and twist.endswith("8d2a") and len(twist) == 7 + 64
    assert odom.startswith("RIHS01_3cc97dc7") and len(odom) == 7 + 64  # the reference's "…e6e0" tail is "…ec6e0"
    assert types.type_hash("humble", "geometry_msgs/msg/Twist") is None  # no type hashes before Iron
    assert types.idl_class("jazzy", "rmw_dds_common/msg/Gid")().serialize() == b"\0\1\0\0" + bytes(16)
    assert types.idl_class("humble", "rmw_dds_common/msg/Gid")().serialize() == b"\0\1\0\0" + bytes(24)


def test_a_service_request_carries_rmw_cyclonedds_header():
    """rmw_cyclonedds' request wire: encapsulation, the client's 8-byte id and 8-byte sequence number (native
    order), then the request; padded to 4 bytes (Serialization.cpp serialize_top_level, serdata.cpp resize)."""
    wire = dds.wire_class("jazzy", "std_srvs/srv/Empty_Request")(client_id=0x0102030405060708, sequence=7)
    raw = wire.serialize().ljust(24, b"\0")
    assert raw == (b"\0\1\0\0" + (0x0102030405060708).to_bytes(8, "little") + (7).to_bytes(8, "little") + b"\0"
                   + b"\0\0\0")
    step = dds.wire_class("jazzy", "twin_msgs/srv/Step_Request")(client_id=1, sequence=2, steps=25)
    assert step.serialize()[20:24] == (25).to_bytes(4, "little")
    # a reply: the same header, then the response as rosbags serialises it (the header keeps its 8-alignment)
    store = types.typestore("jazzy")
    reply = types.new("jazzy", "twin_msgs/srv/Step_Response", success=True, message="stepped", time_s=0.05)
    wire = dds.wire_class("jazzy", "twin_msgs/srv/Step_Response")(client_id=9, sequence=3, success=True,
                                                                   message="stepped", time_s=0.05)
    body = bytes(store.serialize_cdr(types.to_rosbags("jazzy", reply), "twin_msgs/srv/Step_Response"))
    assert wire.serialize() == body[:4] + (9).to_bytes(8, "little") + (3).to_bytes(8, "little") + body[4:]


@pytest.mark.parametrize("distro", types.DISTROS)
def test_discovery_gids_are_the_guids_in_the_distros_layout(distro):
    """ros_discovery_info as rmw_cyclonedds sends it: each GID the entity's 16-byte DDS GUID, padded with zeros
    to Humble's 24 bytes (rmw's RMW_GID_STORAGE_SIZE), not padded on Jazzy; read back by a plain reader."""
    domain = _domain()
    node = dds.Node("probe", dds.GraphOptions(domain, "/robot1", distro))
    writer = node.publisher("odom", fill.ODOMETRY)
    participant = DomainParticipant(domain)
    info = types.idl_class(distro, dds.PARTICIPANT_INFO)
    reader = DataReader(participant, Topic(participant, dds.DISCOVERY_TOPIC, info),
                        qos=Qos(Policy.Reliability.Reliable(10**8), Policy.History.KeepLast(1),
                                Policy.Durability.TransientLocal))
    sample = _until(lambda: _take(reader), what="ros_discovery_info")[-1]
    size = {"humble": 24, "jazzy": 16}[distro]
    assert bytes(sample.gid.data) == node.participant.get_guid().bytes + bytes(size - 16)
    (entry,) = sample.node_entities_info_seq
    assert (entry.node_namespace, entry.node_name) == ("/robot1", "probe")
    assert [bytes(g.data) for g in entry.writer_gid_seq] == [writer.get_guid().bytes + bytes(size - 16)]
    node.close()


def test_names_resolve_as_rcl_resolves_them():
    assert dds.resolve("odom", "/", "kobuki") == "/odom"
    assert dds.resolve("odom", "/robot1", "kobuki") == "/robot1/odom"
    assert dds.resolve("/tf", "/robot1", "kobuki") == "/tf"
    assert dds.resolve("~/step", "/robot1", "kobuki") == "/robot1/kobuki/step"


# ------------------------------------------------------------------ a base on DDS, seen from another process
def _twin(*args, env=None, **kw):
    return subprocess.Popen([sys.executable, "-m", "twin.cli", *args], env=env or dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


@contextlib.contextmanager
def _running(*args):
    proc = _twin(*args)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()


def _until(predicate, timeout_s=60.0, what="the condition"):
    """A hang guard, not a speed requirement."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


class Peer:
    """A stand-in for a ROS 2 node: a plain cyclonedds participant with the types of twin/ros2/types.py."""

    def __init__(self, domain: int):
        self.participant = DomainParticipant(domain)
        self.readers = []
        self._publications = BuiltinDataReader(self.participant, BuiltinTopicDcpsPublication)
        self.seen: dict = {}

    def reader(self, topic: str, msgtype: str, *, reliable=True, depth=50, transient_local=False):
        cls = types.idl_class("jazzy", msgtype)
        qos = Qos(Policy.Reliability.Reliable(10**8) if reliable else Policy.Reliability.BestEffort,
                  Policy.History.KeepLast(depth),
                  Policy.Durability.TransientLocal if transient_local else Policy.Durability.Volatile)
        reader = DataReader(self.participant, Topic(self.participant, topic, cls), qos=qos)
        self.readers.append(reader)
        return reader

    def writer(self, topic: str, msgtype: str):
        cls = types.idl_class("jazzy", msgtype)
        return DataWriter(self.participant, Topic(self.participant, topic, cls),
                          qos=Qos(Policy.Reliability.Reliable(10**8), Policy.History.KeepLast(10)))

    def publications(self) -> dict:
        """Every publication discovered so far, by DDS topic name."""
        self.seen.update({s.topic_name: s for s in self._publications.take(500) if getattr(s, "topic_name", None)})
        return self.seen

    def participants(self) -> dict:
        reader = BuiltinDataReader(self.participant, BuiltinTopicDcpsParticipant)
        time.sleep(0.3)
        return {s.key: s for s in reader.take(100)}


def _take(reader, n=200):
    return [s for s in reader.take(n) if s.sample_info.valid_data]


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_a_peer_sees_the_base_by_ros2_names_types_and_qos_and_drives_it():
    domain = _domain()
    peer = Peer(domain)
    with _running("ros2", "base", "--scenario", str(SCENARIOS / "room_walker.yaml"), "--sim-time",
                  "--real-time-factor", "4", "--domain-id", str(domain)) as base:
        expected = {"rt/odom": ("nav_msgs::msg::dds_::Odometry_", True, 50, False),
                    "rt/tf": ("tf2_msgs::msg::dds_::TFMessage_", True, 100, False),
                    "rt/tf_static": ("tf2_msgs::msg::dds_::TFMessage_", True, 1, True),
                    "rt/joint_states": ("sensor_msgs::msg::dds_::JointState_", True, 100, False),
                    "rt/sensors/imu_data": ("sensor_msgs::msg::dds_::Imu_", True, 100, False),
                    "rt/sensors/core": ("kobuki_ros_interfaces::msg::dds_::SensorState_", True, 100, False),
                    "rt/events/bumper": ("kobuki_ros_interfaces::msg::dds_::BumperEvent_", True, 100, False),
                    "rt/events/cliff": ("kobuki_ros_interfaces::msg::dds_::CliffEvent_", True, 100, False),
                    "rt/events/wheel_drop": ("kobuki_ros_interfaces::msg::dds_::WheelDropEvent_", True, 100, False),
                    "rt/scan": ("sensor_msgs::msg::dds_::LaserScan_", False, 5, False),
                    "rt/clock": ("rosgraph_msgs::msg::dds_::Clock_", True, 1, False),
                    "rr/kobuki/pause_physicsReply": ("std_srvs::srv::dds_::Empty_Response_", True, 10, False),
                    "rr/kobuki/stepReply": ("twin_msgs::srv::dds_::Step_Response_", True, 10, False),
                    "ros_discovery_info": ("rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_", True, 1, True)}
        pubs = _until(lambda: set(expected) <= set(peer.publications()) and peer.seen, what="the base's topics")
        time.sleep(0.3)
        pubs = peer.publications()
        for topic, (typename, reliable, depth, transient_local) in expected.items():
            assert topic in pubs, topic
            p = pubs[topic]
            assert p.type_name == typename, topic
            assert (p.qos[Policy.Reliability] != Policy.Reliability.BestEffort) == reliable, topic
            assert p.qos[Policy.History].depth == depth, topic
            assert (p.qos[Policy.Durability] == Policy.Durability.TransientLocal) == transient_local, topic
        user = pubs["rt/odom"].qos[Policy.Userdata].data.decode()
        assert user == f"typehash={types.type_hash('jazzy', 'nav_msgs/msg/Odometry')};"
        assert pubs["rr/kobuki/stepReply"].qos[Policy.Userdata].data.decode().startswith("serviceid=")
        base_key = pubs["rt/odom"].participant_key
        assert peer.participants()[base_key].qos[Policy.Userdata].data == b"enclave=/;"

        # ros_discovery_info: the node kobuki in /, with its writers' GIDs (the DDS GUIDs of its publications)
        info = peer.reader("ros_discovery_info", dds.PARTICIPANT_INFO, depth=1, transient_local=True)
        sample = _until(lambda: _take(info), what="ros_discovery_info")[-1]
        assert bytes(sample.gid.data) == base_key.bytes
        (node,) = sample.node_entities_info_seq
        assert (node.node_namespace, node.node_name) == ("/", "kobuki")
        gids = {bytes(g.data) for g in node.writer_gid_seq}
        base_writers = {p.key.bytes for p in pubs.values() if p.participant_key == base_key}
        assert gids == base_writers - {pubs["ros_discovery_info"].key.bytes}

        # drive it: 0.2 m/s on commands/velocity, at 10 Hz for 3 s of simulated time
        odom = peer.reader("rt/odom", "nav_msgs/msg/Odometry")
        cmd = peer.writer("rt/commands/velocity", "geometry_msgs/msg/Twist")
        _until(lambda: cmd.get_matched_subscriptions(), what="the base's command subscription")
        kit = Ros2Kit("jazzy")
        samples = []
        t_end = None
        while t_end is None or samples[-1][0] < t_end:
            cmd.write(fill.twist(kit, 0.2, 0.0))
            time.sleep(0.025)
            samples += [(_seconds(s.header.stamp), s.twist.twist.linear.x) for s in _take(odom)]
            if samples and t_end is None:
                t_end = samples[-1][0] + 3.0
        t, v = np.array(samples).T
        assert np.all(np.diff(t) > 0)
        delta3 = base_from_scenario(load_scenario(SCENARIOS / "room_walker.yaml"), None)[0].model.delta.delta3
        late = v[t > t[0] + 2.0]  # eight time constants after the first command
        assert late.size > 20 and np.median(late) == pytest.approx(0.2 / delta3, rel=0.03)
    out, err = base.communicate(timeout=30)
    assert base.returncode == 0, err
    report = json.loads(out.splitlines()[-1])
    assert report["commands_received"] > 20 and report["error"] is None


def test_pause_step_reset_and_reset_odometry_over_dds():
    domain = _domain()
    peer = Peer(domain)
    client_node = dds.Node("test_client", dds.GraphOptions(domain))
    with _running("ros2", "base", "--sim-time", "--real-time-factor", "4", "--paused", "--domain-id", str(domain)):
        odom = peer.reader("rt/odom", "nav_msgs/msg/Odometry")
        truth = peer.reader("rt/ground_truth", "nav_msgs/msg/Odometry")
        step = client_node.client("/kobuki/step", "twin_msgs/srv/Step")
        pause = client_node.client("/kobuki/pause_physics", "std_srvs/srv/Empty")
        resume = client_node.client("/kobuki/unpause_physics", "std_srvs/srv/Empty")
        reset = client_node.client("/kobuki/reset_simulation", "std_srvs/srv/Empty")
        for c in (step, pause, resume, reset):
            _until(c.ready, what="the base's services")
        _until(lambda: odom.get_matched_publications(), what="odometry")
        time.sleep(0.5)
        # paused: nothing after the state at t = 0 (which arrives or not, as the base started before or after us)
        assert all(_seconds(s.header.stamp) == 0.0 for s in _take(odom))
        reply = step.call(steps=25)
        assert reply.success and reply.time_s == pytest.approx(25 * DT_S, abs=1e-12)
        stamps = [_seconds(s.header.stamp) for s in _take(odom)]
        assert stamps == pytest.approx([0.02, 0.04], abs=1e-9)  # the packets the 25 steps crossed
        cmd = peer.writer("rt/commands/velocity", "geometry_msgs/msg/Twist")
        _until(lambda: cmd.get_matched_subscriptions(), what="the command subscription")
        resume.call()
        kit = Ros2Kit("jazzy")
        moved = []
        while not moved or moved[-1].pose.pose.position.x < 0.05:
            cmd.write(fill.twist(kit, 0.2, 0.0))
            time.sleep(0.05)
            moved += _take(truth)
        pause.call()
        time.sleep(0.3)
        _take(odom), _take(truth)
        reset_odom = peer.writer("rt/commands/reset_odometry", "std_msgs/msg/Empty")
        _until(lambda: reset_odom.get_matched_subscriptions(), what="reset_odometry")
        reset_odom.write(types.new("jazzy", "std_msgs/msg/Empty"))
        time.sleep(0.3)
        step.call(steps=10)
        (after,) = _take(odom)
        (where,) = _take(truth)
        assert abs(after.pose.pose.position.x) < 0.2 * 0.02 * 1.5  # one packet's travel, not the run's
        assert where.pose.pose.position.x > 0.05  # the robot stayed where it was
        reset.call()
        (restart,) = _take(odom)
        (home,) = _take(truth)
        assert _seconds(restart.header.stamp) == 0.0 and abs(home.pose.pose.position.x) < 1e-6
    client_node.close()


def _metrics(doc) -> dict:
    m = doc["results"]["twin"]
    return {"max_position_error_m": m["max_position_error_m"], "mean_position_error_m": m["mean_position_error_m"],
            "settled_max_position_error_m": m["settled"]["max_position_error_m"]}


def test_the_controller_node_drives_the_base_lockstepped_as_in_process_even_under_load():
    """paper_circle over DDS, lock-stepped, with a process spinning on each core beside it: the tracking
    errors are the in-process run's. Measured: equal to 1e-18 m (the heading's round trip through a
    quaternion); the bound is 1e-12 m, far below the 0.02 mm a tick of delay costs (docs/ros2.md)."""
    domain = _domain()
    duration = "20"
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        with _running("ros2", "base", "--lockstep", "--scenario", str(SCENARIOS / "paper_circle.yaml"),
                      "--domain-id", str(domain)) as base:
            controller = _twin("ros2", "controller", str(SCENARIOS / "paper_circle.yaml"), "--lockstep",
                               "--duration", duration, "--json", "--domain-id", str(domain))
            out, err = controller.communicate(timeout=300)
            assert controller.returncode == 0, err
    finally:
        for hog in hogs:
            hog.kill()
    base_out, base_err = base.communicate(timeout=30)
    report = json.loads(base_out.splitlines()[-1])
    # none while the controller ran (one when it left, the base waiting out its timeout for the last answer)
    assert all(t > 20.0 for t in report["lockstep_timeouts_at_s"]), base_err
    assert json.loads(out)["ground_truth_paired"] == 1.0  # every tick measured against its own instant
    over_dds = _metrics(json.loads(out))
    local = subprocess.run([sys.executable, "-m", "twin.cli", "run", str(SCENARIOS / "paper_circle.yaml"),
                            "--duration", duration, "--json", "--no-expect", "--out", "/tmp/twin-ros2-local"],
                           capture_output=True, text=True, timeout=300)
    in_process = _metrics(json.loads(local.stdout))
    for key, value in in_process.items():
        assert abs(over_dds[key] - value) < 1e-12, key


def test_bad_graph_options_are_one_line_errors():
    proc = subprocess.run([sys.executable, "-m", "twin.cli", "ros2", "base", "--namespace", "1robot"],
                          capture_output=True, text=True, timeout=60)
    assert_one_line_error(proc, "namespace")
    env = dict(os.environ, ROS_DOMAIN_ID="twelve")
    proc = subprocess.run([sys.executable, "-m", "twin.cli", "ros2", "base"], capture_output=True, text=True,
                          timeout=60, env=env)
    assert_one_line_error(proc, "ROS_DOMAIN_ID")
