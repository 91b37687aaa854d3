"""Round trips with independent readers and writers.

rosbags writes MCAP and sqlite3 bags (JointState, Float64MultiArray, a custom type from .msg
text); `bag echo --json` must decode them exactly. `bag convert` (decode + re-encode in Rust,
our MCAP writer) turns them into Jazzy MCAP bags, which rosbags and mcap + mcap-ros2-support
must read back to the same values.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import cargo_bin
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from test_bags_support import bag_echo, same

CUSTOM_TYPE = "robot_msgs/msg/ArmState"
CUSTOM_DEFINITION = """\
# A custom type with every shape of field.
uint8 MODE_IDLE=0
uint8 MODE_RUN=1
string NAME="arm"
std_msgs/Header header
uint8 mode 1
float64[6] joints
float32[<=4] gains
string<=16 label "none"
int64[] counters
bool[2] flags
robot_msgs/Limit[] limits
# rosbags reads `byte` as int8 (ROS 2 says octet): byte values stay below 128 here.
byte[3] raw
uint8[2] octets
================================================================================
MSG: robot_msgs/Limit
float64 lower
float64 upper
int16 index
"""


def qos() -> Qos:
    forever = QosTime(9223372036, 854775807)
    return Qos(
        QosHistory.KEEP_LAST,
        10,
        QosReliability.RELIABLE,
        QosDurability.VOLATILE,
        forever,
        forever,
        QosLiveliness.AUTOMATIC,
        forever,
        False,
    )


def typestore():
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(CUSTOM_DEFINITION, CUSTOM_TYPE))
    return store


def messages(store) -> list[tuple[str, str, int, object]]:
    header = store.types["std_msgs/msg/Header"]
    time = store.types["builtin_interfaces/msg/Time"]
    joint_state = store.types["sensor_msgs/msg/JointState"]
    multi = store.types["std_msgs/msg/Float64MultiArray"]
    layout = store.types["std_msgs/msg/MultiArrayLayout"]
    dim = store.types["std_msgs/msg/MultiArrayDimension"]
    arm = store.types[CUSTOM_TYPE]
    limit = store.types["robot_msgs/msg/Limit"]
    out = []
    for i in range(30):
        t = 1_700_000_000_000_000_000 + i * 10_000_000
        hdr = header(
            stamp=time(sec=t // 10**9, nanosec=t % 10**9), frame_id=f"base_{i}"
        )
        out.append(
            (
                "/joint_states",
                "sensor_msgs/msg/JointState",
                t,
                joint_state(
                    header=hdr,
                    name=[f"j{k}" for k in range(3)],
                    position=np.array(
                        [0.1 * i, -1.5e-7, float("nan") if i == 3 else 2.0 ** (i - 10)]
                    ),
                    velocity=np.array([float("inf"), -float("inf"), 1 / 3])
                    if i == 5
                    else np.zeros(3),
                    effort=np.array([], dtype=np.float64),
                ),
            )
        )
        out.append(
            (
                "/array",
                "std_msgs/msg/Float64MultiArray",
                t + 1,
                multi(
                    layout=layout(
                        dim=[dim(label="rows", size=2, stride=4)], data_offset=i
                    ),
                    data=np.arange(4, dtype=np.float64) * (i + 0.5),
                ),
            )
        )
        out.append(
            (
                "/arm",
                CUSTOM_TYPE,
                t + 2,
                arm(
                    header=hdr,
                    mode=i % 2,
                    joints=np.linspace(-1, 1, 6) * i,
                    gains=np.array([0.25, 1e-3][: i % 3], dtype=np.float32),
                    label="ünïcode ✓" if i == 7 else "lbl",
                    counters=np.array([2**62 + i, -(2**63)], dtype=np.int64),
                    flags=np.array([True, i % 2 == 0]),
                    limits=[
                        limit(lower=-1.0 * k, upper=float(k), index=-k)
                        for k in range(i % 4)
                    ],
                    raw=np.array([0, 127, i], dtype=np.uint8),
                    octets=np.array([255, i], dtype=np.uint8),
                ),
            )
        )
    return out


def write_with_rosbags(
    path: Path,
    storage: StoragePlugin,
    version: int = 9,
    compression: CompressionMode | None = None,
    little_endian: bool = True,
) -> list[tuple[str, str, int, object]]:
    store = typestore()
    msgs = messages(store)
    writer = Writer(path, version=version, storage_plugin=storage)
    if compression is not None:
        writer.set_compression(compression, CompressionFormat.ZSTD)
    writer.open()
    connections = {}
    for topic, msgtype, _, _ in msgs:
        if topic not in connections:
            connections[topic] = writer.add_connection(
                topic, msgtype, typestore=store, offered_qos_profiles=[qos()]
            )
    for topic, msgtype, t, msg in msgs:
        data = store.serialize_cdr(msg, msgtype, little_endian=little_endian)
        writer.write(connections[topic], t, data)
    writer.close()
    return msgs


def plain_rosbags(store, obj):
    msgtype = getattr(obj, "__msgtype__", None)
    if msgtype is not None:
        names = [
            n
            for n, _ in store.fielddefs[msgtype][1]
            if n != "structure_needs_at_least_one_member"
        ]
        return {n: plain_rosbags(store, getattr(obj, n)) for n in names}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, list):
        return [plain_rosbags(store, x) for x in obj]
    return obj


def plain_mcap_ros2(obj, like):
    """mcap-ros2-support objects -> plain values, shaped like the expected plain value."""
    if isinstance(like, dict):
        return {k: plain_mcap_ros2(getattr(obj, k), v) for k, v in like.items()}
    if isinstance(like, list):
        items = list(obj)
        return [plain_mcap_ros2(x, y) for x, y in zip(items, like)] + items[len(like) :]
    return obj


@pytest.fixture(scope="module")
def bag_bin() -> Path:
    return cargo_bin("bags", "bag")


@pytest.mark.parametrize("version", [8, 9])
@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_rosbags_written_bags_decode_exactly(
    bag_bin: Path, tmp_path: Path, storage, version
) -> None:
    path = tmp_path / "in"
    msgs = write_with_rosbags(path, storage, version)
    store = typestore()
    ours = bag_echo(bag_bin, path)
    assert len(ours) == len(msgs)
    for mine, (topic, msgtype, t, msg) in zip(ours, msgs):
        assert (mine["topic"], mine["type"], mine["log_time_ns"]) == (topic, msgtype, t)
        same(mine["msg"], plain_rosbags(store, msg), topic)


def test_big_endian_messages_decode_exactly(bag_bin: Path, tmp_path: Path) -> None:
    path = tmp_path / "in"
    msgs = write_with_rosbags(path, StoragePlugin.MCAP, little_endian=False)
    store = typestore()
    ours = bag_echo(bag_bin, path)
    assert len(ours) == len(msgs)
    for mine, (topic, _, _, msg) in zip(ours, msgs):
        same(mine["msg"], plain_rosbags(store, msg), topic)


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
@pytest.mark.parametrize("mode", [CompressionMode.FILE, CompressionMode.MESSAGE])
def test_rosbags_compressed_bags_decode_exactly(
    bag_bin: Path, tmp_path: Path, storage, mode
) -> None:
    path = tmp_path / "in"
    msgs = write_with_rosbags(path, storage, 9, mode)
    store = typestore()
    ours = bag_echo(bag_bin, path)
    assert len(ours) == len(msgs)
    for mine, (topic, _, t, msg) in zip(ours, msgs):
        assert (mine["topic"], mine["log_time_ns"]) == (topic, t)
        same(mine["msg"], plain_rosbags(store, msg), topic)


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_rust_written_bags_read_by_rosbags_and_mcap_ros2(
    bag_bin: Path, tmp_path: Path, compression
) -> None:
    source = tmp_path / "in"
    msgs = write_with_rosbags(source, StoragePlugin.SQLITE3)
    store = typestore()
    expected = [
        (topic, msgtype, t, plain_rosbags(store, msg))
        for topic, msgtype, t, msg in msgs
    ]
    out = tmp_path / "out"
    subprocess.run(
        [str(bag_bin), "convert", str(source), str(out), "--compression", compression],
        check=True,
        capture_output=True,
    )

    # rosbags, with only the definitions our writer embedded for the custom type.
    with AnyReader([out], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        got = [
            (
                c.topic,
                c.msgtype,
                t,
                plain_rosbags(reader.typestore, reader.deserialize(raw, c.msgtype)),
            )
            for c, t, raw in reader.messages()
        ]
        qos_seen = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert [g[:3] for g in got] == [e[:3] for e in expected]
    for g, e in zip(got, expected):
        same(g[3], e[3], g[0])
    assert all(profiles == [qos()] for profiles in qos_seen.values())

    # mcap + mcap-ros2-support, reading the .mcap file directly.
    (mcap_file,) = out.glob("*.mcap")
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        decoded = list(reader.iter_decoded_messages(log_time_order=True))
    assert len(decoded) == len(expected)
    for (schema, channel, message, obj), (topic, msgtype, t, plain) in zip(
        decoded, expected
    ):
        assert (channel.topic, schema.name, message.log_time) == (topic, msgtype, t)
        assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
        same(plain_mcap_ros2(obj, plain), plain, topic)
