"""Independent decoding of rosbag2 bags for the `bag` cross-checks (helpers, no tests).

Raw messages come from the `mcap` package (MCAP) or Python's sqlite3 (db3), in file order, then
stably sorted by log time across files (the order `bag echo` promises); each message is decoded
by rosbags with the schema text the bag carries, or rosbags' Jazzy store where the bag has none
or only a placeholder.
"""

from __future__ import annotations

import json
import math
import sqlite3
import subprocess
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML


def storage_files(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    meta = path / "metadata.yaml"
    if meta.exists():
        info = YAML(typ="safe").load(meta.read_text())["rosbag2_bagfile_information"]
        return [path / Path(p).name for p in info["relative_file_paths"]]
    return sorted(p for p in path.iterdir() if p.suffix in (".mcap", ".db3"))


def raw_messages(path: Path) -> list[tuple[str, str, int, bytes, str | None]]:
    """(topic, type, log_time_ns, data, definition text or None) in log-time order."""
    out = []
    for file in storage_files(path):
        if file.suffix == ".mcap":
            with file.open("rb") as f:
                for schema, channel, message in make_reader(f).iter_messages(
                    log_time_order=False
                ):
                    text = schema.data.decode() if schema is not None else None
                    out.append(
                        (
                            channel.topic,
                            schema.name,
                            message.log_time,
                            message.data,
                            text,
                        )
                    )
        else:
            db = sqlite3.connect(file)
            topics = {
                row[0]: (row[1], row[2])
                for row in db.execute("SELECT id, name, type FROM topics")
            }
            rows = db.execute(
                "SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id"
            )
            # sqlite3 definitions of old bags are placeholders: rosbags' store decodes those.
            out += [(*topics[t], ts, bytes(data), None) for t, ts, data in rows]
            db.close()
    out.sort(key=lambda m: m[2])
    return out


class Decoder:
    """rosbags decoding with per-type registration of the bag's own definitions."""

    def __init__(self) -> None:
        self.store = get_typestore(Stores.ROS2_JAZZY)

    def decode(self, msgtype: str, data: bytes, definition: str | None) -> dict:
        if definition is not None and msgtype not in self.store.fielddefs:
            self.store.register(get_types_from_msg(definition, msgtype))
        return self.plain(self.store.deserialize_cdr(data, msgtype))

    def plain(self, obj: object) -> object:
        msgtype = getattr(obj, "__msgtype__", None)
        if msgtype is not None:
            names = [name for name, _ in self.store.fielddefs[msgtype][1]]
            return {
                n: self.plain(getattr(obj, n))
                for n in names
                if n != "structure_needs_at_least_one_member"
            }
        if isinstance(obj, np.ndarray):
            return [self.plain(x) for x in obj.tolist()]
        if isinstance(obj, list):
            return [self.plain(x) for x in obj]
        return obj


SPECIAL = {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}


def same(ours: object, theirs: object, where: str) -> None:
    """Assert equality; floats exactly, or equal as float32 (ours prints float32 shortest)."""
    if isinstance(ours, str) and ours in SPECIAL and isinstance(theirs, float):
        ours = SPECIAL[ours]
    if (
        isinstance(theirs, float)
        and isinstance(ours, (int, float))
        and not isinstance(ours, bool)
    ):
        if math.isnan(theirs):
            assert math.isnan(ours), f"{where}: {ours} != NaN"
        else:
            assert ours == theirs or np.float32(ours) == np.float32(theirs), (
                f"{where}: {ours} != {theirs}"
            )
        return
    if isinstance(theirs, dict):
        assert isinstance(ours, dict), f"{where}: {ours!r} is not an object"
        assert list(ours) == list(theirs), (
            f"{where}: fields {list(ours)} != {list(theirs)}"
        )
        for key in theirs:
            same(ours[key], theirs[key], f"{where}.{key}")
        return
    if isinstance(theirs, list):
        assert isinstance(ours, list) and len(ours) == len(theirs), (
            f"{where}: {ours!r} != {theirs!r}"
        )
        for i, (a, b) in enumerate(zip(ours, theirs)):
            same(a, b, f"{where}[{i}]")
        return
    assert ours == theirs and type(ours) is type(theirs), (
        f"{where}: {ours!r} != {theirs!r}"
    )


def bag_echo(bag_bin: Path, path: Path, *args: str) -> list[dict]:
    result = subprocess.run(
        [str(bag_bin), "echo", str(path), "--json", *args],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    return [json.loads(line) for line in result.stdout.splitlines()]


def assert_echo_matches_reference(bag_bin: Path, path: Path) -> int:
    ours = bag_echo(bag_bin, path)
    reference = raw_messages(path)
    assert len(ours) == len(reference)
    decoder = Decoder()
    for i, (mine, (topic, msgtype, log_time, data, definition)) in enumerate(
        zip(ours, reference)
    ):
        assert (mine["topic"], mine["type"], mine["log_time_ns"]) == (
            topic,
            msgtype,
            log_time,
        ), i
        same(
            mine["msg"],
            decoder.decode(msgtype, data, definition),
            f"{path.name}#{i} {topic}",
        )
    return len(ours)
