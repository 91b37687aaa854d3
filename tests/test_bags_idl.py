"""Bags with `ros2idl` definitions, as rosbag2 stores them for types that only have an .idl:
every IDL text after a line of 80 `=` and an `IDL: pkg/msg/Name` line. The IDL is what rosidl
generated for ROS 2 Jazzy's test_msgs (bags/testdata/idl/test_msgs); rosbags writes the bags
(MCAP and sqlite3, its writer stores the text under encoding ros2idl) and, with its own IDL
parser, is the reference for what every message decodes to.
"""

from __future__ import annotations

import json
import re
import sqlite3
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO_ROOT, cargo_bin
from mcap.reader import make_reader
from rosbags.interfaces import Nodetype
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_idl, get_typestore
from test_bags_support import Decoder, same

TEST_MSGS = REPO_ROOT / "bags" / "testdata" / "idl" / "test_msgs" / "msg"
TOPICS = {
    "/arrays": "Arrays",
    "/bounded": "BoundedSequences",
    "/unbounded": "UnboundedSequences",
    "/strings": "Strings",
    "/nested": "MultiNested",
    "/empty": "Empty",
    "/builtins": "Builtins",
}
DTYPES = {
    "bool": np.bool_,
    "byte": np.int8,
    "char": np.uint8,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


@pytest.fixture(scope="module")
def bag_bin() -> Path:
    return cargo_bin("bags", "bag")


def includes(name: str) -> list[str]:
    """test_msgs types an IDL file #includes, transitively (with itself first)."""
    order = [name]
    for other in re.findall(
        r'#include "test_msgs/msg/(\w+)\.idl"', (TEST_MSGS / f"{name}.idl").read_text()
    ):
        order += [n for n in includes(other) if n not in order]
    return order


def rosbag2_text(name: str) -> str:
    """The ros2idl text rosbag2 would store: each IDL file as it is, after its header. (The
    builtin_interfaces that Builtins includes are left out: bag completes them itself.)"""
    sep = "=" * 80
    return "\n".join(
        f"{sep}\nIDL: test_msgs/msg/{n}\n{(TEST_MSGS / f'{n}.idl').read_text()}"
        for n in includes(name)
    )


def reference_store():
    """rosbags' store with test_msgs from the same IDL (its parser does not skip #include
    lines, so they are blanked for it)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(TEST_MSGS.glob("*.idl")):
        if path.stem == "WStrings":  # rosbags cannot serialize wstring
            continue
        types.update(get_types_from_idl(re.sub(r"(?m)^#.*$", "", path.read_text())))
    store.register(types)
    return store


def sample(store, msgtype: str, rng: np.random.Generator) -> object:
    """A message with a random value in every field (byte values 0..127: rosbags holds `byte`
    as int8, see test_bags_definitions.py::test_byte_is_0_to_255)."""
    _, fields = store.fielddefs[msgtype]

    def scalar(base: str, bound: int):
        if base == "string":
            n = int(rng.integers(0, (bound or 12) + 1))
            return "".join(chr(int(c)) for c in rng.integers(97, 123, n))
        if base == "bool":
            return bool(rng.integers(0, 2))
        if base in ("float32", "float64"):
            return DTYPES[base](rng.normal() * 100).item()
        info = np.iinfo(DTYPES[base])
        low, high = (0, 127) if base == "byte" else (int(info.min), int(info.max))
        return int(rng.integers(low, high, endpoint=True, dtype=DTYPES[base]))

    def value(desc):
        kind, arg = desc
        if kind == Nodetype.BASE:
            return scalar(*arg)
        if kind == Nodetype.NAME:
            return sample(store, arg, rng)
        (sub_kind, sub_arg), size = arg
        n = size if kind == Nodetype.ARRAY else int(rng.integers(0, (size or 3) + 1))
        items = [value((sub_kind, sub_arg)) for _ in range(n)]
        if sub_kind == Nodetype.BASE and sub_arg[0] in DTYPES:
            return np.array(items, dtype=DTYPES[sub_arg[0]])
        return items

    return store.types[msgtype](**{name: value(desc) for name, desc in fields})


def write_bag(path: Path, storage: StoragePlugin, store) -> list:
    rng = np.random.default_rng(18)
    writer = Writer(path, version=9, storage_plugin=storage)
    writer.open()
    connections = {}
    for topic, name in TOPICS.items():
        msgtype = f"test_msgs/msg/{name}"
        connections[topic] = writer.add_connection(
            topic,
            msgtype,
            msgdef=rosbag2_text(name),
            rihs01=store.hash_rihs01(msgtype),
        )
    expected = []
    for i in range(4):
        for topic, name in TOPICS.items():
            msgtype = f"test_msgs/msg/{name}"
            data = store.serialize_cdr(sample(store, msgtype, rng), msgtype)
            t = 1_000 + 10 * i + len(expected) % len(TOPICS)
            writer.write(connections[topic], t, data)
            expected.append((topic, msgtype, t, data))
    writer.close()
    return expected


def stored_encodings(path: Path) -> set[str]:
    (file,) = [p for p in path.iterdir() if p.suffix in (".mcap", ".db3")]
    if file.suffix == ".mcap":
        with file.open("rb") as f:
            summary = make_reader(f).get_summary()
        return {s.encoding for s in summary.schemas.values()}
    db = sqlite3.connect(file)
    rows = db.execute("SELECT encoding FROM message_definitions").fetchall()
    db.close()
    return {r[0] for r in rows}


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_ros2idl_definitions_decode_as_rosbags_decodes_them(
    bag_bin: Path, tmp_path: Path, storage: StoragePlugin
) -> None:
    store = reference_store()
    path = tmp_path / "idl"
    expected = write_bag(path, storage, store)
    assert stored_encodings(path) == {"ros2idl"}
    result = subprocess.run(
        [str(bag_bin), "echo", str(path), "--json", "--strict"],
        capture_output=True,
        text=True,
        check=False,
        env={"PATH": "/usr/bin:/bin"},
    )
    assert result.returncode == 0, result.stderr
    ours = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(ours) == len(expected) == 4 * len(TOPICS)
    decoder = Decoder()
    decoder.store = store
    for mine, (topic, msgtype, t, data) in zip(ours, expected):
        assert (mine["topic"], mine["type"], mine["log_time_ns"]) == (topic, msgtype, t)
        same(mine["msg"], decoder.plain(store.deserialize_cdr(data, msgtype)), topic)
    # Nothing fell back to another source but for Builtins' builtin_interfaces.
    warnings = [x for x in result.stderr.splitlines() if "warning" in x]
    assert warnings == [], result.stderr

    info = subprocess.run(
        [str(bag_bin), "info", str(path)],
        capture_output=True,
        text=True,
        check=False,
        env={"PATH": "/usr/bin:/bin"},
    )
    assert info.returncode == 0, info.stderr
    lines = {
        line.split("|")[0].split()[-1]: line
        for line in info.stdout.splitlines()
        if "Topic:" in line
    }
    assert lines["/nested"].endswith("Definition: the bag"), lines["/nested"]
    assert lines["/builtins"].endswith(
        "Definition: the bag, completed from the built-in store"
    ), lines["/builtins"]


def test_convert_writes_ros2idl_topics_as_ros2msg_that_rosbags_reads(
    bag_bin: Path, tmp_path: Path
) -> None:
    store = reference_store()
    path = tmp_path / "idl"
    expected = write_bag(path, StoragePlugin.MCAP, store)
    out = tmp_path / "out"
    result = subprocess.run(
        [str(bag_bin), "convert", str(path), str(out), "--compression", "none"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert stored_encodings(out) == {"ros2msg"}
    (file,) = out.glob("*.mcap")
    # rosbags decodes the converted messages from the written ros2msg schemas alone.
    decoder = Decoder()
    reference = Decoder()
    reference.store = store
    got = []
    with file.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(
            log_time_order=True
        ):
            got.append(
                (
                    channel.topic,
                    message.log_time,
                    decoder.decode(schema.name, message.data, schema.data.decode()),
                )
            )
    assert len(got) == len(expected)
    for (topic, t, msg), (e_topic, msgtype, e_t, data) in zip(got, expected):
        assert (topic, t) == (e_topic, e_t)
        same(msg, reference.plain(store.deserialize_cdr(data, msgtype)), topic)
