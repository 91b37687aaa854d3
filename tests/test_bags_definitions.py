"""Bags as real robots record them, cross-checked with rosbags: definitions found as ROS finds
them (the bag, --msg-path, AMENT_PREFIX_PATH, the built-in store), topics that cannot be
decoded skipped with one line each (never stopping the rest unless --strict), service event
topics, `byte` as 0..255, and empty bags.
"""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO_ROOT, cargo_bin
from mcap.reader import make_reader
from mcap.writer import Writer as McapWriter
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from test_bags_roundtrip import (
    CUSTOM_DEFINITION,
    CUSTOM_TYPE,
    messages,
    plain_rosbags,
    qos,
    typestore,
)
from test_bags_support import same

ARM_MSG = CUSTOM_DEFINITION.split("=" * 80)[0]
LIMIT_MSG = "float64 lower\nfloat64 upper\nint16 index\n"
ADD_TWO_INTS = "int64 a\nint64 b\n---\nint64 sum\n"
# rosbags (0.11.9) renames `pkg/srv/Name` types it parses to `pkg/srv/msg/Name`: the reference
# messages are built from the same layouts under `msg` names (the CDR bytes do not carry names).
EVENT_TYPES = {
    "acme_srvs/msg/AddTwoInts_Request": "int64 a\nint64 b\n",
    "acme_srvs/msg/AddTwoInts_Response": "int64 sum\n",
    "acme_srvs/msg/AddTwoInts_Event": "service_msgs/msg/ServiceEventInfo info\n"
    "acme_srvs/msg/AddTwoInts_Request[<=1] request\n"
    "acme_srvs/msg/AddTwoInts_Response[<=1] response\n",
    "std_srvs/msg/SetBool_Request": "bool data\n",
    "std_srvs/msg/SetBool_Response": "bool success\nstring message\n",
    "std_srvs/msg/SetBool_Event": "service_msgs/msg/ServiceEventInfo info\n"
    "std_srvs/msg/SetBool_Request[<=1] request\n"
    "std_srvs/msg/SetBool_Response[<=1] response\n",
}


@pytest.fixture(scope="module")
def bag_bin() -> Path:
    return cargo_bin("bags", "bag")


def run(
    bag_bin: Path, *args: str, env: dict | None = None
) -> subprocess.CompletedProcess:
    full_env = {k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}
    full_env.update(env or {})
    return subprocess.run(
        [str(bag_bin), *map(str, args)],
        capture_output=True,
        text=True,
        check=False,
        env=full_env,
    )


def echo_json(result: subprocess.CompletedProcess) -> list[dict]:
    return [json.loads(line) for line in result.stdout.splitlines()]


def drop_definitions(path: Path) -> None:
    """What an old or foreign recorder leaves: no message_definitions rows."""
    (db3,) = path.glob("*.db3")
    db = sqlite3.connect(db3)
    db.execute("DELETE FROM message_definitions")
    db.commit()
    db.close()


def share_tree(root: Path) -> Path:
    (root / "robot_msgs" / "msg").mkdir(parents=True)
    (root / "robot_msgs" / "msg" / "ArmState.msg").write_text(ARM_MSG)
    (root / "robot_msgs" / "msg" / "Limit.msg").write_text(LIMIT_MSG)
    (root / "acme_srvs" / "srv").mkdir(parents=True)
    (root / "acme_srvs" / "srv" / "AddTwoInts.srv").write_text(ADD_TWO_INTS)
    return root


@pytest.fixture()
def foreign_bag(tmp_path: Path) -> tuple[Path, list]:
    """A sqlite3 bag (rosbags' writer) of JointState, Float64MultiArray and a custom type, with
    no definitions at all."""
    path = tmp_path / "foreign"
    store = typestore()
    msgs = messages(store)
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3)
    writer.open()
    connections = {}
    for topic, msgtype, t, msg in msgs:
        if topic not in connections:
            connections[topic] = writer.add_connection(
                topic, msgtype, typestore=store, offered_qos_profiles=[qos()]
            )
        writer.write(connections[topic], t, store.serialize_cdr(msg, msgtype))
    writer.close()
    drop_definitions(path)
    return path, [
        (topic, msgtype, t, plain_rosbags(store, m)) for topic, msgtype, t, m in msgs
    ]


def test_unknown_type_is_skipped_with_one_line_and_the_rest_printed(
    bag_bin: Path, foreign_bag
) -> None:
    path, expected = foreign_bag
    result = run(bag_bin, "echo", path, "--json")
    assert result.returncode == 0, result.stderr
    known = [e for e in expected if e[0] != "/arm"]
    ours = echo_json(result)
    assert [(m["topic"], m["log_time_ns"]) for m in ours] == [
        (e[0], e[2]) for e in known
    ]
    for mine, e in zip(ours, known):
        same(mine["msg"], e[3], e[0])
    skipped = [line for line in result.stderr.splitlines() if "/arm" in line]
    assert len(skipped) == 1, result.stderr
    assert CUSTOM_TYPE in skipped[0] and "30 of 30 messages not decoded" in skipped[0]
    assert "--msg-path DIR" in skipped[0] and "AMENT_PREFIX_PATH" in skipped[0]
    # One warning per topic that falls back to the built-in store, not one per use.
    builtin = [line for line in result.stderr.splitlines() if "built-in store" in line]
    assert len([line for line in builtin if "/joint_states" in line]) == 1, (
        result.stderr
    )

    named = run(bag_bin, "echo", path, "--json", "--topic", "/arm", "--topic", "/array")
    assert named.returncode == 3, named.stderr
    assert len(echo_json(named)) == 30
    assert "could not be decoded: /arm" in named.stderr
    strict = run(bag_bin, "echo", path, "--json", "--strict")
    assert strict.returncode == 1
    last = strict.stderr.splitlines()[-1]
    assert last.startswith("bag: error:") and "/arm" in last, strict.stderr


def test_msg_path_and_ament_prefix_path_supply_the_definition(
    bag_bin: Path, foreign_bag, tmp_path: Path
) -> None:
    path, expected = foreign_bag
    share = share_tree(tmp_path / "defs")
    prefix = tmp_path / "prefix"
    share_tree(prefix / "share")
    for args, env, source in [
        (["--msg-path", share], {}, f"--msg-path {share}"),
        ([], {"AMENT_PREFIX_PATH": f"/nonexistent:{prefix}"}, "AMENT_PREFIX_PATH"),
    ]:
        result = run(bag_bin, "echo", path, "--json", *args, env=env)
        assert result.returncode == 0, result.stderr
        ours = echo_json(result)
        assert len(ours) == len(expected)
        for mine, (topic, msgtype, t, plain) in zip(ours, expected):
            assert (mine["topic"], mine["type"], mine["log_time_ns"]) == (
                topic,
                msgtype,
                t,
            )
            same(mine["msg"], plain, topic)
        info = run(bag_bin, "info", path, *args, env=env)
        assert info.returncode == 0, info.stderr
        lines = {
            line.split("|")[0].split()[-1]: line
            for line in info.stdout.splitlines()
            if "Topic:" in line
        }
        assert f"Definition: {source}" in lines["/arm"], lines["/arm"]
        assert "Definition: the built-in store" in lines["/joint_states"]
    info = run(bag_bin, "info", path)
    assert "Definition: none found" in info.stdout


def test_convert_copies_undecodable_topics_unchanged(
    bag_bin: Path, foreign_bag, tmp_path: Path
) -> None:
    path, expected = foreign_bag
    out = tmp_path / "out"
    result = run(bag_bin, "convert", path, out, "--compression", "none")
    assert result.returncode == 0, result.stderr
    assert "/arm" in result.stderr and "copied unchanged" in result.stderr
    db = sqlite3.connect(next(path.glob("*.db3")))
    original = [
        bytes(row[0])
        for row in db.execute(
            "SELECT data FROM messages JOIN topics ON topics.id = topic_id "
            "WHERE name = '/arm' ORDER BY timestamp"
        )
    ]
    db.close()
    (mcap_file,) = out.glob("*.mcap")
    with mcap_file.open("rb") as f:
        copied = [
            m.data for _, c, m in make_reader(f).iter_messages() if c.topic == "/arm"
        ]
    assert copied == original
    # The copy decodes once the definition is given, exactly as rosbags decodes the original.
    ours = echo_json(
        run(bag_bin, "echo", out, "--json", "--msg-path", share_tree(tmp_path / "d"))
    )
    assert len(ours) == len(expected)
    for mine, (topic, _, t, plain) in zip(ours, expected):
        assert (mine["topic"], mine["log_time_ns"]) == (topic, t)
        same(mine["msg"], plain, topic)
    assert (
        run(bag_bin, "convert", path, tmp_path / "strict", "--strict").returncode == 1
    )


def service_store():
    store = get_typestore(Stores.ROS2_JAZZY)
    for name, text in EVENT_TYPES.items():
        store.register(get_types_from_msg(text, name))
    return store


def service_events(store) -> list[tuple[str, str, int, object]]:
    info_type = store.types["service_msgs/msg/ServiceEventInfo"]
    time = store.types["builtin_interfaces/msg/Time"]
    out = []
    for i in range(6):
        t = 1_700_000_000_000_000_000 + i * 1_000_000
        # rosbag2 records a request and a response event per call: a request, then its reply.
        kind = i % 2
        info = info_type(
            event_type=kind,
            stamp=time(sec=1, nanosec=i),
            client_gid=np.arange(16, dtype=np.uint8),
            sequence_number=i // 2,
        )
        req = store.types["acme_srvs/msg/AddTwoInts_Request"](a=i, b=-(2**40))
        rsp = store.types["acme_srvs/msg/AddTwoInts_Response"](sum=i - 2**40)
        add = store.types["acme_srvs/msg/AddTwoInts_Event"](
            info=info,
            request=[req] if kind == 0 else [],
            response=[rsp] if kind else [],
        )
        out.append(("/add/_service_event", "acme_srvs/srv/AddTwoInts_Event", t, add))
        set_req = store.types["std_srvs/msg/SetBool_Request"](data=bool(i % 3))
        set_rsp = store.types["std_srvs/msg/SetBool_Response"](
            success=True, message=f"ok {i}"
        )
        setb = store.types["std_srvs/msg/SetBool_Event"](
            info=info, request=[set_req], response=[set_rsp] if kind else []
        )
        out.append(
            ("/enable/_service_event", "std_srvs/srv/SetBool_Event", t + 1, setb)
        )
    return out


def write_service_mcap(path: Path, store, msgs, schema_text: dict) -> None:
    """An MCAP file as rosbag2 writes it, with the schema text given per type."""
    path.mkdir()
    with (path / "events.mcap").open("wb") as f:
        writer = McapWriter(f)
        writer.start(profile="ros2", library="test")
        channels = {}
        for topic, msgtype, _, _ in msgs:
            if topic in channels:
                continue
            schema = writer.register_schema(
                msgtype, "ros2msg", schema_text[msgtype].encode()
            )
            channels[topic] = writer.register_channel(topic, "cdr", schema)
        for topic, msgtype, t, msg in msgs:
            data = store.serialize_cdr(msg, msg.__msgtype__)
            writer.add_message(channels[topic], log_time=t, data=data, publish_time=t)
        writer.finish()


def test_service_events_decode_and_convert(bag_bin: Path, tmp_path: Path) -> None:
    store = service_store()
    msgs = service_events(store)
    expected = [
        (topic, msgtype, t, plain_rosbags(store, m)) for topic, msgtype, t, m in msgs
    ]
    # The .srv text under the event's name (as the recorder finds it for a service), and an
    # empty schema (no definition: the built-in store, or --msg-path, supply the .srv).
    bag = tmp_path / "events"
    write_service_mcap(
        bag,
        store,
        msgs,
        {
            "acme_srvs/srv/AddTwoInts_Event": ADD_TWO_INTS,
            "std_srvs/srv/SetBool_Event": "",
        },
    )
    result = run(bag_bin, "echo", bag / "events.mcap", "--json")
    # An empty schema text is a type without fields: it does not fit the data, so the built-in
    # store's definition (from std_srvs' .srv) is used instead.
    assert result.returncode == 0, result.stderr
    ours = echo_json(result)
    assert len(ours) == len(expected)
    for mine, (topic, msgtype, t, plain) in zip(ours, expected):
        assert (mine["topic"], mine["type"], mine["log_time_ns"]) == (topic, msgtype, t)
        same(mine["msg"], plain, topic)

    # Written back: each schema our MCAP carries is the complete event layout. No ROS .msg
    # parser accepts `pkg/srv/Name_Event` as a name (rosidl's, in mcap-ros2-support, rejects
    # the underscore; rosbags renames `srv` types to `pkg/srv/msg/Name`), so rosbags parses each
    # schema text under a `msg` name and decodes the written bytes with it alone.
    out = tmp_path / "out"
    assert run(bag_bin, "convert", bag / "events.mcap", out).returncode == 0
    (mcap_file,) = out.glob("*.mcap")
    got = []
    with mcap_file.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(
            log_time_order=True
        ):
            fresh = get_typestore(Stores.ROS2_JAZZY)
            name = schema.name.replace("/srv/", "/msg/")
            fresh.register(get_types_from_msg(schema.data.decode(), name))
            obj = fresh.deserialize_cdr(message.data, name)
            got.append(
                (
                    channel.topic,
                    schema.name,
                    message.log_time,
                    plain_rosbags(fresh, obj),
                )
            )
    assert [g[:3] for g in got] == [e[:3] for e in expected]
    for g, e in zip(got, expected):
        same(g[3], e[3], g[0])


def test_byte_is_0_to_255(bag_bin: Path, tmp_path: Path) -> None:
    """`byte` is ROS 2's `octet`, 0..255. The reference is ROS 2 Jazzy's rosidl itself:
    rosidl_adapter 4.6.6 (the PyPI ros-rosidl-adapter wheel) turns a .msg `byte` into IDL
    `octet` and accepts byte values "same as uint8", >= 0 and <= 255 (`parse_primitive_value_
    string`); rosidl_generator_py holds octets as `bytes`; test_msgs' own Arrays.msg has
    `byte[3] byte_values_default [0, 1, 255]`, and the Arrays.idl rosidl made of it
    (bags/testdata/idl) `@default (value="(0, 1, 255)")` for an `octet__3` (bags/tests/idl.rs
    checks that default comes out as [0, 1, 255]). On the wire the reference here is
    mcap-ros2-support 0.6.0, whose dynamic decoder and encoder read and write `byte` as uint8. rosbags 0.11.9 is no reference for this: it holds `byte`
    as int8 (-1 for 0xff), equal to ours only modulo 256."""
    name = "acme_msgs/msg/Bytes"
    text = "byte one\nbyte[3] three\nbyte[] many\nuint8 octet\n"
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(text, name))
    bytes_type = store.types[name]
    path = tmp_path / "bytes"
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conn = writer.add_connection("/bytes", name, typestore=store)
    msg = bytes_type(
        one=-1,
        three=np.array([0, 127, -128], dtype=np.int8),
        many=np.array([-2, 5], dtype=np.int8),
        octet=255,
    )
    data = store.serialize_cdr(msg, name)
    writer.write(conn, 1, data)
    writer.close()
    (line,) = echo_json(run(bag_bin, "echo", path, "--json"))
    expected = {"one": 255, "three": [0, 127, 128], "many": [254, 5], "octet": 255}
    assert line["msg"] == expected
    # mcap-ros2-support decodes the same bytes to the same values...
    decode = generate_dynamic(name, text)[name]
    theirs = decode(data)
    assert {k: getattr(theirs, k) for k in expected} == {
        "one": 255,
        "three": b"\x00\x7f\x80",
        "many": b"\xfe\x05",
        "octet": 255,
    }
    # ... reads what `convert` encodes from our values as those values ...
    out = tmp_path / "out"
    assert run(bag_bin, "convert", path, out).returncode == 0
    (written,) = out.glob("*.mcap")
    with written.open("rb") as f:
        ((_, _, message),) = list(make_reader(f).iter_messages())
    assert message.data == data
    # ... and what it encodes from 255 decodes to 255 here.
    encode = serialize_dynamic(name, text)[name]
    wire = encode({"one": 255, "three": b"\x01\x02\xff", "many": b"\xff", "octet": 1})
    other = tmp_path / "other"
    other.mkdir()
    with (other / "other.mcap").open("wb") as f:
        mcap = McapWriter(f)
        mcap.start(profile="ros2", library="test")
        schema = mcap.register_schema(name, "ros2msg", text.encode())
        channel = mcap.register_channel("/bytes", "cdr", schema)
        mcap.add_message(channel, log_time=5, data=wire, publish_time=5)
        mcap.finish()
    (line,) = echo_json(run(bag_bin, "echo", other / "other.mcap", "--json"))
    assert line["msg"] == {"one": 255, "three": [1, 2, 255], "many": [255], "octet": 1}
    # rosbags agrees modulo 256 only.
    plain = plain_rosbags(store, store.deserialize_cdr(data, name))
    assert [v % 256 for v in plain["many"]] == expected["many"]
    assert plain["one"] == -1


def test_empty_bag_is_said_to_be_empty(bag_bin: Path, tmp_path: Path) -> None:
    path = tmp_path / "empty"
    store = get_typestore(Stores.ROS2_JAZZY)
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3)
    writer.open()
    writer.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
    writer.close()
    info = run(bag_bin, "info", path)
    assert info.returncode == 0, info.stderr
    assert "2262" not in info.stdout
    assert "Start:             none (no messages)" in info.stdout
    assert "Messages:          0" in info.stdout
    echo = run(bag_bin, "echo", path)
    assert echo.returncode == 0 and echo.stdout == ""
    assert "has no messages" in echo.stderr


SERVICES = REPO_ROOT / "bags" / "testdata" / "rosbag2" / "services"


def rosbag2_service_reference(path: Path) -> list[tuple[str, int, dict]]:
    """rosbag2's own service recording, decoded by rosbags: the event layout from the .srv text
    the MCAP file carries, registered under `msg` names."""
    store = get_typestore(Stores.ROS2_JAZZY)
    out = []
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(
            log_time_order=True
        ):
            name = schema.name.replace("/srv/", "/msg/")
            if name not in store.fielddefs and schema.name.endswith("_Event"):
                request, response = schema.data.decode().split("---")
                base = name.removesuffix("_Event")
                store.register(get_types_from_msg(request, f"{base}_Request"))
                store.register(get_types_from_msg(response, f"{base}_Response"))
                store.register(
                    get_types_from_msg(
                        "service_msgs/msg/ServiceEventInfo info\n"
                        f"{base}_Request[<=1] request\n{base}_Response[<=1] response\n",
                        name,
                    )
                )
            elif name not in store.fielddefs:
                store.register(get_types_from_msg(schema.data.decode(), name))
            obj = store.deserialize_cdr(message.data, name)
            out.append((channel.topic, message.log_time, plain_rosbags(store, obj)))
    return out


@pytest.mark.parametrize("name", ["only_services.mcap", "topics_and_services.mcap"])
def test_rosbag2_service_recordings_decode_as_rosbags(bag_bin: Path, name: str) -> None:
    result = run(bag_bin, "echo", SERVICES / name, "--json")
    assert result.returncode == 0, result.stderr
    ours = echo_json(result)
    theirs = rosbag2_service_reference(SERVICES / name)
    assert [(m["topic"], m["log_time_ns"]) for m in ours] == [t[:2] for t in theirs]
    for mine, (topic, _, plain) in zip(ours, theirs):
        same(mine["msg"], plain, topic)
    events = [m for m in ours if m["topic"] == "/add_two_ints/_service_event"]
    assert events and all(
        len(m["msg"]["request"]) + len(m["msg"]["response"]) == 1 for m in events
    )
    info = run(bag_bin, "info", SERVICES / name)
    line = next(
        x for x in info.stdout.splitlines() if "/add_two_ints/_service_event" in x
    )
    assert "Definition: the bag, completed from the built-in store" in line, line


def test_rosbag2_service_recording_without_definition(
    bag_bin: Path, tmp_path: Path
) -> None:
    """rosbag2's sqlite3 service recording has no definition of AddTwoInts_Event: the events
    decode from the built-in store (example_interfaces is in it), or from the .srv on
    --msg-path, and equal the MCAP recording's as rosbags decodes them."""
    db3 = SERVICES / "topics_and_services.db3"
    reference = [
        m
        for m in rosbag2_service_reference(SERVICES / "topics_and_services.mcap")
        if m[0] == "/add_two_ints/_service_event"
    ]
    share = tmp_path / "share"
    (share / "example_interfaces" / "srv").mkdir(parents=True)
    (share / "example_interfaces" / "srv" / "AddTwoInts.srv").write_text(ADD_TWO_INTS)
    for args, source in [
        ([], "the built-in store"),
        (["--msg-path", share], f"--msg-path {share}"),
    ]:
        full = run(bag_bin, "echo", db3, "--json", "--strict", *args)
        assert full.returncode == 0, full.stderr
        events = [
            m for m in echo_json(full) if m["topic"] == "/add_two_ints/_service_event"
        ]
        assert len(events) == len(reference) == 6
        for mine, (topic, _, msg) in zip(events, reference):
            same(mine["msg"]["request"], msg["request"], topic)
            same(mine["msg"]["response"], msg["response"], topic)
        info = run(bag_bin, "info", db3, *args)
        assert info.returncode == 0, info.stderr
        (line,) = [x for x in info.stdout.splitlines() if "add_two_ints/_service" in x]
        assert f"Definition: {source}" in line, line


VENDORED = REPO_ROOT / "bags" / "third_party" / "ros_interfaces"


def test_control_msgs_decode_from_the_built_in_store(
    bag_bin: Path, tmp_path: Path
) -> None:
    """A ros2_control JointTrajectoryController's state topic, recorded without definitions
    (sqlite3), decodes from the built-in store exactly as rosbags decodes it with control_msgs'
    own Jazzy .msg files (bags/third_party/ros_interfaces, the store's source)."""
    name = "control_msgs/msg/JointTrajectoryControllerState"
    store = get_typestore(Stores.ROS2_JAZZY)
    text = VENDORED / "control_msgs" / "msg" / "JointTrajectoryControllerState.msg"
    store.register(get_types_from_msg(text.read_text(), name))
    t = store.types
    point = t["trajectory_msgs/msg/JointTrajectoryPoint"]
    multi = t["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"]
    duration = t["builtin_interfaces/msg/Duration"]
    vector = t["geometry_msgs/msg/Vector3"]
    transform = t["geometry_msgs/msg/Transform"]
    twist = t["geometry_msgs/msg/Twist"]
    quaternion = t["geometry_msgs/msg/Quaternion"]
    path = tmp_path / "jtc"
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3)
    writer.open()
    conn = writer.add_connection(
        "/joint_trajectory_controller/controller_state", name, typestore=store
    )

    def jp(i: int, scale: float) -> object:
        values = np.array([scale * i, -scale, 0.5 + i], dtype=np.float64)
        return point(
            positions=values,
            velocities=values * 2,
            accelerations=np.array([], dtype=np.float64),
            effort=values[:1],
            time_from_start=duration(sec=i, nanosec=250_000_000),
        )

    def mp(i: int, x: float) -> object:
        return multi(
            transforms=[
                transform(
                    translation=vector(x=x, y=i, z=-1.0),
                    rotation=quaternion(x=0.0, y=0.0, z=0.6, w=0.8),
                )
            ],
            velocities=[
                twist(linear=vector(x=x, y=0, z=0), angular=vector(x=0, y=0, z=i))
            ],
            accelerations=[],
            time_from_start=duration(sec=0, nanosec=i),
        )

    expected = []
    for i in range(5):
        msg = store.types[name](
            header=t["std_msgs/msg/Header"](
                stamp=t["builtin_interfaces/msg/Time"](sec=100 + i, nanosec=7),
                frame_id="base_link",
            ),
            joint_names=["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"],
            reference=jp(i, 1.0),
            feedback=jp(i, 0.9),
            error=jp(i, 0.1),
            output=jp(i, 2.0),
            multi_dof_joint_names=["world_to_base"],
            multi_dof_reference=mp(i, 1.5),
            multi_dof_feedback=mp(i, 1.25),
            multi_dof_error=mp(i, 0.25),
            multi_dof_output=mp(i, 0.0),
            speed_scaling_factor=0.5 + i / 10,
        )
        data = store.serialize_cdr(msg, name)
        writer.write(conn, 1000 + i, data)
        expected.append(plain_rosbags(store, store.deserialize_cdr(data, name)))
    writer.close()
    drop_definitions(path)

    result = run(bag_bin, "echo", path, "--json", "--strict")
    assert result.returncode == 0, result.stderr
    ours = echo_json(result)
    assert [m["type"] for m in ours] == [name] * 5
    for i, (mine, theirs) in enumerate(zip(ours, expected)):
        same(mine["msg"], theirs, f"message {i}")
    info = run(bag_bin, "info", path)
    assert info.returncode == 0, info.stderr
    (line,) = [x for x in info.stdout.splitlines() if "controller_state" in x]
    assert "Definition: the built-in store" in line, line
