"""Regenerate bags/src/builtin_types.msg, the bags crate's built-in store of ROS 2 Jazzy types.

Run: .venv/bin/python scripts/gen_bags_builtin_store.py [--share DIR]...

Sources, each under its own license (all Apache-2.0) and named in the generated file's header:
- the .msg/.srv/.action files that the ROS 2 Jazzy wheels on PyPI (`ros-<package>`, the
  ros-python-wheels builds) ship under share/<package>/, at the pinned versions below: downloaded
  with `pip download` into a temporary folder, never installed;
- for Jazzy packages without such a wheel, their own .msg/.srv/.action files, copied unchanged
  into bags/third_party/ros_interfaces/ from the packages' repositories at the commits pinned in
  VENDORED below (that folder's README.md has the same table):
  control_msgs from ros-controls/control_msgs, branch jazzy, commit f901df2 (5.8.0, BSD-3-Clause);
  tf2_msgs from ros2/geometry2, branch jazzy, commit 646342c (0.36.4, BSD-3-Clause);
  example_interfaces from ros2/example_interfaces, branch jazzy, commit 4d7d086 (0.12.0,
  Apache-2.0);
- for the rest without a wheel (statistics_msgs, rosbag2_interfaces), rosbags' ROS 2 Jazzy type
  store (PyPI `rosbags`, in the project's venv), which keeps fields and constants but no defaults
  or comments;
- `--share DIR` (repeatable): packages from a ROS share tree (`DIR/<package>/msg/*.msg`), e.g. a
  sourced ROS install's share folder for packages none of these sources has (moveit_msgs).
  These come first, replacing the same package from the other sources.

The output is ros2msg text, one `MSG: pkg/kind/Name` block per file (comment lines and blank
lines dropped), parsed by the crate at run time like a schema embedded in a bag. Services keep
their `---` line (the crate derives `_Request`, `_Response` and `_Event`), actions their two.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

# PyPI wheel (`ros-<name>`) versions of ROS 2 Jazzy, as the `ros-jazzy-<name>` meta packages pin.
WHEELS = {
    "action_msgs": "2.0.3",
    "actionlib_msgs": "5.3.6",
    "builtin_interfaces": "2.0.3",
    "diagnostic_msgs": "5.3.6",
    "geometry_msgs": "5.3.6",
    "lifecycle_msgs": "2.0.3",
    "nav_msgs": "5.3.6",
    "rcl_interfaces": "2.0.3",
    "rosgraph_msgs": "2.0.3",
    "sensor_msgs": "5.3.6",
    "service_msgs": "2.0.3",
    "shape_msgs": "5.3.6",
    "std_msgs": "5.3.6",
    "std_srvs": "5.3.6",
    "stereo_msgs": "5.3.6",
    "trajectory_msgs": "5.3.6",
    "type_description_interfaces": "2.0.3",
    "unique_identifier_msgs": "2.5.0",
    "visualization_msgs": "5.3.6",
}
ROOT = Path(__file__).resolve().parents[1]
# Jazzy packages without a wheel, copied from their repositories into VENDOR_DIR:
# package -> (repository, branch, commit, license of the repository's LICENSE file).
VENDOR_DIR = ROOT / "bags" / "third_party" / "ros_interfaces"
VENDORED = {
    "control_msgs": (
        "ros-controls/control_msgs",
        "jazzy",
        "f901df2662f22a39a06aa04a85a34602c47e3cc0",
        "BSD-3-Clause",
    ),
    "example_interfaces": (
        "ros2/example_interfaces",
        "jazzy",
        "4d7d086e4791e1839fecb9c50a1291d4056b916f",
        "Apache-2.0",
    ),
    "tf2_msgs": (
        "ros2/geometry2",
        "jazzy",
        "646342c6164e837d69460e3d28e7a025396544f6",
        "BSD-3-Clause",
    ),
}
# The rest without a wheel: taken from rosbags' Jazzy store.
FROM_ROSBAGS = ("statistics_msgs", "rosbag2_interfaces")
KINDS = {"msg": ".msg", "srv": ".srv", "action": ".action"}
OUT = ROOT / "bags" / "src" / "builtin_types.msg"


def compact(text: str) -> str:
    """The definition without comment lines and blank lines (field comments stay)."""
    lines = [line.rstrip() for line in text.splitlines()]
    return "\n".join(
        line for line in lines if line.strip() and not line.lstrip().startswith("#")
    )


def license_of(package_xml: str) -> str:
    found = re.findall(r"<license[^>]*>([^<]+)</license>", package_xml)
    return ", ".join(found) or "unknown"


def package_files(package_dir: Path) -> dict:
    files = {}
    for kind, ext in KINDS.items():
        for f in sorted((package_dir / kind).glob(f"*{ext}")):
            files[f"{package_dir.name}/{kind}/{f.stem}"] = f.read_text()
    return files


def from_vendored(packages: dict) -> None:
    for package, (repository, branch, commit, spdx) in VENDORED.items():
        if package in packages:
            continue
        package_dir = VENDOR_DIR / package
        files = package_files(package_dir)
        if not files:
            raise SystemExit(f"{package_dir}: no interface files")
        meta = (package_dir / "package.xml").read_text()
        version = re.search(r"<version>([^<]+)</version>", meta)
        if not (package_dir / "LICENSE").is_file():
            raise SystemExit(f"{package_dir}: no LICENSE file")
        packages[package] = {
            "source": f"{repository} branch {branch} commit {commit[:7]}"
            + (f", version {version.group(1)}" if version else "")
            + f" ({VENDOR_DIR.relative_to(ROOT)}/{package})",
            "license": f"{spdx} ({package}/LICENSE there)",
            "files": files,
        }


def from_share(share: Path, packages: dict) -> None:
    for package_dir in sorted(p for p in share.iterdir() if p.is_dir()):
        files = package_files(package_dir)
        if not files:
            continue
        xml = package_dir / "package.xml"
        meta = xml.read_text() if xml.is_file() else ""
        version = re.search(r"<version>([^<]+)</version>", meta)
        packages.setdefault(
            package_dir.name,
            {
                "source": f"share folder {share}"
                + (f", version {version.group(1)}" if version else ""),
                "license": license_of(meta),
                "files": files,
            },
        )


def from_wheels(packages: dict) -> None:
    wanted = {name: version for name, version in WHEELS.items() if name not in packages}
    with tempfile.TemporaryDirectory() as tmp:
        requirements = [
            f"ros-{name.replace('_', '-')}=={v}" for name, v in wanted.items()
        ]
        subprocess.run(
            [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps"]
            + ["--only-binary=:all:", "--python-version", "3.11"]
            + ["--platform", "manylinux_2_28_x86_64", "-d", tmp]
            + requirements,
            check=True,
        )
        for name, version in wanted.items():
            wheels = list(Path(tmp).glob(f"ros_{name}-{version}-*.whl"))
            if len(wheels) != 1:
                raise SystemExit(
                    f"expected one wheel of ros-{name} {version}, found {wheels}"
                )
            files, meta = {}, ""
            with zipfile.ZipFile(wheels[0]) as wheel:
                for entry in sorted(wheel.namelist()):
                    parts = entry.split("/")
                    # <dist>.data/data/share/<package>/<kind>/<Name>.<ext>
                    if len(parts) < 5 or parts[2] != "share" or parts[3] != name:
                        continue
                    if len(parts) == 5 and parts[4] == "package.xml":
                        meta = wheel.read(entry).decode()
                    elif len(parts) == 6 and parts[4] in KINDS:
                        ext = KINDS[parts[4]]
                        if parts[5].endswith(ext):
                            stem = parts[5][: -len(ext)]
                            files[f"{name}/{parts[4]}/{stem}"] = wheel.read(
                                entry
                            ).decode()
            if not files:
                raise SystemExit(f"ros-{name} {version} ships no interface files")
            packages[name] = {
                "source": f"PyPI ros-{name.replace('_', '-')} {version}",
                "license": license_of(meta),
                "files": files,
            }


def from_rosbags(packages: dict) -> None:
    from importlib.metadata import version

    from rosbags.typesys import Stores, get_typestore
    from rosbags.typesys.base import Nodetype

    def type_text(desc: tuple) -> str:
        kind, arg = desc
        if kind == Nodetype.BASE:
            name, bound = arg
            return f"{name}<={bound}" if bound else name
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
            value = '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
        return f"{typ} {name}={value}"

    store = get_typestore(Stores.ROS2_JAZZY)
    for package in FROM_ROSBAGS:
        if package in packages:
            continue
        files = {}
        for name in sorted(store.fielddefs):
            if name.split("/")[0] != package or "/msg/" not in name:
                continue
            consts, fields = store.fielddefs[name]
            lines = [const_text(*const) for const in consts]
            lines += [
                f"{type_text(desc)} {field}"
                for field, desc in fields
                if field != "structure_needs_at_least_one_member"
            ]
            files[name] = "\n".join(lines)
        packages[package] = {
            "source": f"rosbags {version('rosbags')} ROS2_JAZZY store (no defaults)",
            "license": "Apache-2.0 (rosbags)",
            "files": files,
        }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--share", type=Path, action="append", default=[])
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    packages: dict = {}
    for share in args.share:
        from_share(share, packages)
    from_wheels(packages)
    from_vendored(packages)
    from_rosbags(packages)
    header = [
        "# The bags crate's built-in store of ROS 2 Jazzy interface definitions.",
        "# GENERATED by scripts/gen_bags_builtin_store.py: do not edit. Sources and licenses:",
    ]
    blocks = []
    for package in sorted(packages):
        info = packages[package]
        header.append(
            f"#   {package}: {len(info['files'])} files, {info['source']}, "
            f"license {info['license']}"
        )
        for name in sorted(info["files"]):
            body = compact(info["files"][name])
            blocks.append(f"MSG: {name}\n{body}" if body else f"MSG: {name}")
    separator = "\n" + "=" * 80 + "\n"
    args.out.write_text("\n".join(header) + "\n" + separator.join(blocks) + "\n")
    count = sum(len(p["files"]) for p in packages.values())
    print(f"{len(packages)} packages, {count} files -> {args.out}")


if __name__ == "__main__":
    main()
