"""`bag states` on a TF + Odometry + JointState recording written by rosbags, with the mapping
shipped in bags/README.md (x, y, yaw, v, w) and joint selection by name: every state equals what
rosbags' decoding of the same messages gives (yaw computed here from the quaternion).
"""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO_ROOT, cargo_bin
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

T0 = 1_700_000_000_000_000_000
STEP = 20_000_000
JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]


@pytest.fixture(scope="module")
def bag_bin() -> Path:
    return cargo_bin("bags", "bag")


def readme_mapping() -> str:
    text = (REPO_ROOT / "bags" / "README.md").read_text()
    (block,) = re.findall(r"```toml\n# tf-odometry\n(.*?)```", text, re.DOTALL)
    return block


def quaternion(yaw: float) -> tuple[float, float, float, float]:
    return 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def write_robot_bag(path: Path, steps: int) -> None:
    store = get_typestore(Stores.ROS2_JAZZY)
    t = store.types
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    tf = writer.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=store)
    odom = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store)
    js = writer.add_connection(
        "/joint_states", "sensor_msgs/msg/JointState", typestore=store
    )

    def header(ns: int, frame: str):
        return t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id=frame,
        )

    vec = t["geometry_msgs/msg/Vector3"]
    quat = t["geometry_msgs/msg/Quaternion"]
    for i in range(steps):
        ns = T0 + i * STEP
        yaw = -3.0 + 0.35 * i
        stamped = [
            t["geometry_msgs/msg/TransformStamped"](
                header=header(ns, parent),
                child_frame_id=child,
                transform=t["geometry_msgs/msg/Transform"](
                    translation=vec(x=x, y=y, z=0.0),
                    rotation=quat(*q),
                ),
            )
            for parent, child, x, y, q in [
                ("base_link", "lidar", 0.2, 0.0, (0.0, 0.0, 0.0, 1.0)),
                ("odom", "base_link", 0.1 * i, 2.0 - 0.05 * i, quaternion(yaw)),
            ][:: 1 if i % 2 else -1]
        ]
        msg = t["tf2_msgs/msg/TFMessage"](transforms=stamped)
        writer.write(tf, ns, store.serialize_cdr(msg, "tf2_msgs/msg/TFMessage"))
        pose = t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                orientation=quat(*quaternion(yaw)),
            ),
            covariance=np.zeros(36),
        )
        twist = t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](
                linear=vec(x=0.3 + 0.01 * i, y=0.0, z=0.0),
                angular=vec(x=0.0, y=0.0, z=0.35 / 0.02),
            ),
            covariance=np.zeros(36),
        )
        msg = t["nav_msgs/msg/Odometry"](
            header=header(ns, "odom"),
            child_frame_id="base_link",
            pose=pose,
            twist=twist,
        )
        writer.write(
            odom, ns + 3_000_000, store.serialize_cdr(msg, "nav_msgs/msg/Odometry")
        )
        names = JOINTS[i % 3 :] + JOINTS[: i % 3]
        msg = t["sensor_msgs/msg/JointState"](
            header=header(ns, ""),
            name=names,
            position=np.array([JOINTS.index(n) + 0.001 * i for n in names]),
            velocity=np.array([]),
            effort=np.array([]),
        )
        writer.write(
            js, ns + 4_000_000, store.serialize_cdr(msg, "sensor_msgs/msg/JointState")
        )
    writer.close()


def reference_states(path: Path) -> list[list[float]]:
    """(x, y, yaw, v, w, shoulder_lift) per /odom message, from rosbags' decoding."""
    from rosbags.highlevel import AnyReader

    with AnyReader(
        [path], default_typestore=get_typestore(Stores.ROS2_JAZZY)
    ) as reader:
        decoded = [
            (c.topic, t, reader.deserialize(raw, c.msgtype))
            for c, t, raw in reader.messages()
        ]
    out = []
    for topic, t, msg in decoded:
        if topic != "/odom":
            continue
        tf = min(
            (d for d in decoded if d[0] == "/tf"),
            key=lambda d: abs(d[1] - t),
        )[2]
        (base,) = [s for s in tf.transforms if s.child_frame_id == "base_link"]
        q = base.transform.rotation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        js = min(
            (d for d in decoded if d[0] == "/joint_states"), key=lambda d: abs(d[1] - t)
        )[2]
        lift = js.position[list(js.name).index("shoulder_lift_joint")]
        out.append(
            [
                base.transform.translation.x,
                base.transform.translation.y,
                yaw,
                msg.twist.twist.linear.x,
                msg.twist.twist.angular.z,
                float(lift),
            ]
        )
    return out


def test_readme_tf_odometry_mapping_equals_rosbags(
    bag_bin: Path, tmp_path: Path
) -> None:
    path = tmp_path / "robot"
    write_robot_bag(path, 18)
    mapping = tmp_path / "map.toml"
    mapping.write_text(
        readme_mapping()
        + '\n[[state]]\ntopic = "/joint_states"\nfields = ["position[name=shoulder_lift_joint]"]\n'
    )
    result = subprocess.run(
        [str(bag_bin), "states", str(path), "--map", str(mapping), "--csv"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    header, *rows = result.stdout.splitlines()
    assert header.split(",")[3:] == [
        "/tf:transforms[child_frame_id=base_link].transform.translation.x",
        "/tf:transforms[child_frame_id=base_link].transform.translation.y",
        "/tf:yaw(transforms[child_frame_id=base_link].transform.rotation)",
        "/odom:twist.twist.linear.x",
        "/odom:twist.twist.angular.z",
        "/joint_states:position[name=shoulder_lift_joint]",
    ]
    ours = [[float(v) for v in row.split(",")[3:]] for row in rows]
    theirs = reference_states(path)
    assert len(ours) == len(theirs) == 18
    for i, (a, b) in enumerate(zip(ours, theirs)):
        assert a == pytest.approx(b, abs=1e-12), i
