"""Regenerate bags/src/builtin_types.msg, the fallback type store, from rosbags' ROS 2 Jazzy store.

Run: .venv/bin/python bags/tools/gen_builtin_store.py
The output is ros2msg text (types separated by `MSG: pkg/msg/Name` blocks), parsed by the crate at
run time like any schema embedded in a bag.
"""

from pathlib import Path

from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.base import Nodetype

PACKAGES = (
    "builtin_interfaces",
    "std_msgs",
    "geometry_msgs",
    "sensor_msgs",
    "nav_msgs",
    "rcl_interfaces",
    "trajectory_msgs",
    "diagnostic_msgs",
    "tf2_msgs",
    "unique_identifier_msgs",
    "service_msgs",
    "action_msgs",
    "shape_msgs",
    "visualization_msgs",
    "statistics_msgs",
    "rosbag2_interfaces",
    "lifecycle_msgs",
    "rosgraph_msgs",
)


def base_text(desc: tuple) -> str:
    name, bound = desc
    return f"{name}<={bound}" if bound else name


def type_text(desc: tuple) -> str:
    kind, arg = desc
    if kind == Nodetype.BASE:
        return base_text(arg)
    if kind == Nodetype.NAME:
        return arg
    sub, size = arg
    inner = type_text(sub)
    if kind == Nodetype.ARRAY:
        return f"{inner}[{size}]"
    return f"{inner}[<={size}]" if size else f"{inner}[]"


def const_text(name: str, typ: str, value: object) -> str:
    if isinstance(value, bool):
        value = "true" if value else "false"
    elif isinstance(value, str):
        value = repr(value)
    return f"{typ} {name}={value}"


def main() -> None:
    store = get_typestore(Stores.ROS2_JAZZY)
    blocks = []
    for name in sorted(store.fielddefs):
        if name.split("/")[0] not in PACKAGES or "/msg/" not in name:
            continue
        consts, fields = store.fielddefs[name]
        lines = [f"MSG: {name}"]
        lines += [const_text(*const) for const in consts]
        lines += [
            f"{type_text(desc)} {field}"
            for field, desc in fields
            if field != "structure_needs_at_least_one_member"
        ]
        blocks.append("\n".join(lines))
    separator = "\n" + "=" * 80 + "\n"
    out = Path(__file__).resolve().parent.parent / "src" / "builtin_types.msg"
    out.write_text(separator.join(blocks) + "\n")
    print(f"{len(blocks)} types -> {out}")


if __name__ == "__main__":
    main()
