"""`colcon build` of the whole workspace with ROS 2 Jazzy from PyPI (.venv-ros): sac_eo_msgs through
ament_cmake + rosidl, sac_eo_nodes through colcon-ros-cargo + cargo-ament-build (crates.io),
sac_eo_sim_bridge as ament_python, bags and sac_eo as plain cargo packages. colcon runs from
.venv-ros (scripts/setup-ros-venv installs requirements/colcon.txt there) with the venv as the
underlay, as a user without /opt/ros would run it:

    AMENT_PREFIX_PATH=$PWD/.venv-ros CMAKE_PREFIX_PATH=$PWD/.venv-ros \\
        .venv-ros/bin/colcon build --cmake-args -DPython3_EXECUTABLE=$PWD/.venv-ros/bin/python

Then, in the environment of `. install/setup.sh`: the generated sac_eo_msgs Python package
imported is the install tree's (not the venv's own copy), the executables are where `ros2 run`
finds them (<prefix>/lib/<package>/<name>), and the installed bridge (--transport auto: rclpy)
and the installed learner train together, read by an rclpy /learner/status subscriber.

The cargo packages' colcon build directories are links to the cargo target directory, as in
tests/test_colcon_build.py (whose cargo-ament-build this test shares). Domain id 54.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest
from conftest import REPO_ROOT, cargo_target_dir
from ros2_support import RclpyStatusListener, ros_python
from test_colcon_build import (
    CARGO_PACKAGES,
    cache_dir,
    cargo_ament_build,
    executable,
    package_prefix,
    run_logged,
)

DOMAIN_ID = 54
TASK = "point_mass-easy"


@pytest.fixture(scope="module")
def ros_workspace(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    python = ros_python()
    venv = python.parent.parent
    colcon = venv / "bin" / "colcon"
    if not colcon.is_file():
        pytest.fail(f"no colcon in {venv}: scripts/setup-ros-venv installs it")
    cache = cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    tool_bin = cargo_ament_build(cache)
    root = tmp_path_factory.mktemp("ros_colcon_ws")
    # A fresh build base: a CMake build directory kept from an earlier run kept installing into
    # that run's install base. Only the cargo packages' directories (links) are shared.
    build_base = root / "build"
    build_base.mkdir(parents=True, exist_ok=True)
    target = cargo_target_dir().resolve()
    target.mkdir(parents=True, exist_ok=True)
    for package in CARGO_PACKAGES:
        link = build_base / package
        if not (link.is_symlink() and link.resolve() == target):
            if link.is_symlink() or link.is_file():
                link.unlink()
            elif link.exists():
                shutil.rmtree(link)
            link.symlink_to(target, target_is_directory=True)
    env = {
        **os.environ,
        "PATH": os.pathsep.join([str(tool_bin), str(venv / "bin"), os.environ["PATH"]]),
        "AMENT_PREFIX_PATH": str(venv),
        "CMAKE_PREFIX_PATH": str(venv),
    }
    env.pop("PYTHONPATH", None)
    started = time.monotonic()
    run_logged(
        [
            str(colcon),
            *("--log-base", str(root / "log"), "build", "--base-paths", str(REPO_ROOT)),
            *("--build-base", str(build_base), "--install-base", str(root / "install")),
            *("--event-handlers", "console_direct+"),
            *("--cmake-args", f"-DPython3_EXECUTABLE={python}", "-DBUILD_TESTING=OFF"),
        ],
        root / "colcon-build.log",
        cwd=root,
        env=env,
    )
    print(f"colcon build with sac_eo_msgs: {time.monotonic() - started:.1f} s")
    script = f". {root / 'install' / 'setup.sh'} && {python} -c 'import json, os; print(json.dumps(dict(os.environ)))'"
    result = subprocess.run(
        ["sh", "-c", script], env=env, capture_output=True, text=True, check=True
    )
    return root, json.loads(result.stdout.splitlines()[-1])


def test_colcon_builds_sac_eo_msgs_with_rosidl_and_every_other_package(
    ros_workspace,
) -> None:
    root, env = ros_workspace
    install = root / "install"
    msgs_prefix = package_prefix(env, "sac_eo_msgs")
    assert msgs_prefix == install / "sac_eo_msgs"
    for package in ("sac_eo_nodes", "sac_eo_sim_bridge"):
        assert package_prefix(env, package) == install / package
    # C and Python type support, as rosidl_default_generators makes them.
    libraries = {
        path.name for path in (msgs_prefix / "lib").glob("libsac_eo_msgs__*.so")
    }
    for kind in (
        "rosidl_generator_c",
        "rosidl_typesupport_c",
        "rosidl_typesupport_fastrtps_c",
        "rosidl_generator_py",
    ):
        assert f"libsac_eo_msgs__{kind}.so" in libraries, libraries
    assert (msgs_prefix / "share/sac_eo_msgs/msg/Transition.msg").is_file()
    # The sourced environment imports the install tree's generated package, and it works.
    probe = subprocess.run(
        [
            str(ros_python()),
            "-c",
            (
                "import sac_eo_msgs.msg as m; t = m.Transition(observation=[1.5]); "
                "print(m.__file__); print(t.observation.tolist())"
            ),
        ],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert probe.returncode == 0, probe.stderr
    where, values = probe.stdout.split()
    assert Path(where).is_relative_to(msgs_prefix), where
    assert values == "[1.5]"
    for name in ("learner", "bag_replay", "topic"):
        executable(env, "sac_eo_nodes", name)
    bridge = executable(env, "sac_eo_sim_bridge", "bridge")
    # The installed entry script runs on the ROS venv's Python (the one colcon ran from).
    assert bridge.read_text().splitlines()[0] == f"#!{ros_python()}", (
        bridge.read_text()[:200]
    )


def test_installed_bridge_on_rclpy_trains_the_installed_learner(
    ros_workspace, tmp_path: Path
) -> None:
    _, env = ros_workspace
    learner = executable(env, "sac_eo_nodes", "learner")
    bridge = executable(env, "sac_eo_sim_bridge", "bridge")
    params = (
        package_prefix(env, "sac_eo_nodes")
        / "share/sac_eo_nodes/params/quickstart.yaml"
    )
    status = RclpyStatusListener(DOMAIN_ID, tmp_path)
    children = []
    try:
        with_env = {**env, "MUJOCO_GL": "disable", "PYTHONUNBUFFERED": "1"}
        for name, command in (
            (
                "learner",
                [
                    learner,
                    *("--ros-args", "--params-file", params),
                    *(
                        "-p",
                        f"domain_id:={DOMAIN_ID}",
                        "-p",
                        f"run_dir:={tmp_path / 'run'}",
                    ),
                    *("-p", "status_rate_hz:=4.0"),
                ],
            ),
            (
                "bridge",
                [
                    bridge,
                    "--task",
                    TASK,
                    "--domain-id",
                    DOMAIN_ID,
                    "--log-level",
                    "INFO",
                ],
            ),
        ):
            log = (tmp_path / f"{name}.log").open("w")
            process = subprocess.Popen(
                [str(part) for part in command],
                stdout=log,
                stderr=subprocess.STDOUT,
                env=with_env,
                cwd=tmp_path,
            )
            children.append((name, process))
        trained = status.wait_until(
            lambda s: s.phase == "training" and s.updates > 0,
            120,
            "the installed pair training",
        )
        assert trained.dropped_wrong_size == trained.dropped_non_finite == 0, trained
        assert "on rclpy domain" in (tmp_path / "bridge.log").read_text()
    finally:
        for _, process in children:
            process.terminate()
        for name, process in children:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        status.close()
    print((tmp_path / "bridge.log").read_text()[-400:])
