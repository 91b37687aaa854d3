"""The repository as a colcon workspace, without ROS: `colcon build` of every package that needs no
rosidl (sac_eo_nodes through colcon-ros-cargo + cargo-ament-build, sac_eo_sim_bridge as
ament_python, the plain cargo crates bags, nn_engine and sac_eo; sac_eo_msgs is ament_cmake +
rosidl and is ignored), the install tree `ros2 run` and `ros2 launch` rely on, and the installed
learner and bridge training together with the installed params file.

Tools: colcon from requirements/colcon.txt in its own venv, cargo-ament-build from crates.io,
both cached under $CARGO_TARGET_DIR/colcon (or target/colcon) and reused while unchanged. The
colcon build directories of the cargo packages are links to the cargo target directory the rest
of the tests build in, so colcon compiles only what a plain `cargo build` has not.
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import REPO_ROOT, cargo_target_dir
from ruamel.yaml import YAML

CARGO_AMENT_BUILD_VERSION = "0.1.11"
REQUIREMENTS = REPO_ROOT / "requirements" / "colcon.txt"
# Domain ids 40-49 belong to the colcon and multi-host tests.
DOMAIN_ID = 40
CARGO_PACKAGES = ("bags", "nn_engine", "sac_eo", "sac_eo_nodes")
NODES_BINARIES = ("bag_replay", "dds_bench", "learner", "topic", "wire_peer")
PARAMS_FILES = ("learner.yaml", "quickstart.yaml", "multihost.yaml")


def cache_dir() -> Path:
    return Path(os.environ.get("SAC_EO_COLCON_CACHE", cargo_target_dir() / "colcon"))


def run_logged(command: list[str], log: Path, **kwargs) -> None:
    """Runs a setup or build command; on failure the assertion shows the end of its output."""
    started = time.monotonic()
    with log.open("w") as out:
        result = subprocess.run(
            command, stdout=out, stderr=subprocess.STDOUT, check=False, **kwargs
        )
    print(
        f"{' '.join(command[:3])} ...: {time.monotonic() - started:.1f} s (log {log})"
    )
    if result.returncode != 0:
        tail = log.read_text(errors="replace")[-6000:]
        pytest.fail(f"{' '.join(command)} exited {result.returncode}:\n{tail}")


def colcon_venv(cache: Path) -> Path:
    """The colcon venv, (re)installed when requirements/colcon.txt changed."""
    venv = cache / "venv"
    stamp = venv / ".requirements-sha256"
    digest = hashlib.sha256(REQUIREMENTS.read_bytes()).hexdigest()
    if (
        not (venv / "bin" / "colcon").is_file()
        or not stamp.is_file()
        or stamp.read_text() != digest
    ):
        shutil.rmtree(venv, ignore_errors=True)
        cache.mkdir(parents=True, exist_ok=True)
        run_logged([sys.executable, "-m", "venv", str(venv)], cache / "venv.log")
        # Every dependency is pinned in the file; --no-deps keeps out the PyPI cargo-ament-build
        # binary wheel and colcon-core's pytest plugins (see the file's header).
        run_logged(
            [
                str(venv / "bin" / "pip"),
                "install",
                "--quiet",
                "--no-deps",
                "-r",
                str(REQUIREMENTS),
            ],
            cache / "pip.log",
        )
        stamp.write_text(digest)
    return venv


def cargo_ament_build(cache: Path) -> Path:
    """cargo-ament-build from crates.io, installed once per version."""
    root = cache / f"cargo-ament-build-{CARGO_AMENT_BUILD_VERSION}"
    binary = root / "bin" / "cargo-ament-build"
    if not binary.is_file():
        run_logged(
            [
                "cargo",
                "install",
                "cargo-ament-build",
                "--locked",
                "--version",
                CARGO_AMENT_BUILD_VERSION,
                "--root",
                str(root),
            ],
            cache / "cargo-install.log",
            # Its own target directory: the install must not rebuild the project's.
            env={
                **os.environ,
                "CARGO_TARGET_DIR": str(cache / "cargo-ament-build-target"),
            },
        )
        shutil.rmtree(cache / "cargo-ament-build-target", ignore_errors=True)
    return binary.parent


class Workspace:
    def __init__(self, root: Path, venv: Path, tool_bin: Path):
        self.root = root
        self.install = root / "install"
        self.colcon = str(venv / "bin" / "colcon")
        self.env = {**os.environ, "PATH": f"{tool_bin}{os.pathsep}{os.environ['PATH']}"}
        # Colcon's own package environment hooks would otherwise see the test venv's.
        self.env.pop("PYTHONPATH", None)

    def colcon_run(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [self.colcon, "--log-base", str(self.root / "log"), *args],
            cwd=self.root,
            env=self.env,
            capture_output=True,
            text=True,
            check=False,
        )

    def sourced_env(self) -> dict[str, str]:
        """The environment after `. install/setup.sh`, as a user's shell has it."""
        script = f". {self.install / 'setup.sh'} && {sys.executable} -c 'import json, os; print(json.dumps(dict(os.environ)))'"
        result = subprocess.run(
            ["sh", "-c", script],
            env=self.env,
            capture_output=True,
            text=True,
            check=True,
        )
        return json.loads(result.stdout.splitlines()[-1])


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Workspace:
    started = time.monotonic()
    cache = cache_dir()
    venv = colcon_venv(cache)
    tool_bin = cargo_ament_build(cache)
    ws = Workspace(tmp_path_factory.mktemp("colcon_ws"), venv, tool_bin)
    build_base = cache / "build"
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
    # The user's command, from a workspace whose source is this repository. sac_eo_msgs needs
    # ament_cmake and rosidl, which only a ROS install has: ignored (as if absent), not skipped,
    # since a skipped package must already be installed for its dependents (the bridge).
    run_logged(
        [
            ws.colcon,
            "--log-base",
            str(ws.root / "log"),
            "build",
            "--base-paths",
            str(REPO_ROOT),
            "--packages-ignore",
            "sac_eo_msgs",
            "--build-base",
            str(build_base),
            "--install-base",
            str(ws.install),
            "--event-handlers",
            "console_direct+",
        ],
        ws.root / "colcon-build.log",
        cwd=ws.root,
        env=ws.env,
    )
    print(f"colcon tools + build: {time.monotonic() - started:.1f} s")
    return ws


def test_colcon_discovers_every_package_with_its_build_type(
    workspace: Workspace,
) -> None:
    result = workspace.colcon_run("list", "--base-paths", str(REPO_ROOT))
    assert result.returncode == 0, result.stderr
    found = {line.split()[0]: line.split()[-1] for line in result.stdout.splitlines()}
    assert found == {
        "bags": "(cargo)",
        "nn_engine": "(cargo)",
        "sac_eo": "(cargo)",
        "sac_eo_msgs": "(ros.ament_cmake)",
        "sac_eo_nodes": "(ament_cargo)",
        "sac_eo_sim_bridge": "(ros.ament_python)",
    }, (
        f"{result.stdout}\nsim_bridge is found only when the root Cargo.toml lists it in "
        "[workspace.metadata.colcon] additional-packages (a virtual cargo workspace stops colcon's "
        "directory crawl at the repository root)"
    )


def package_prefix(env: dict[str, str], package: str) -> Path:
    """What `ros2 run` / `ros2 pkg prefix` do: the first AMENT_PREFIX_PATH entry whose ament
    index lists the package."""
    for prefix in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if (
            prefix
            and (
                Path(prefix) / "share/ament_index/resource_index/packages" / package
            ).is_file()
        ):
            return Path(prefix)
    raise AssertionError(
        f"{package} is in no ament index of AMENT_PREFIX_PATH={env.get('AMENT_PREFIX_PATH')}"
    )


def executable(env: dict[str, str], package: str, name: str) -> Path:
    """The file `ros2 run <package> <name>` starts: <prefix>/lib/<package>/<name>."""
    path = package_prefix(env, package) / "lib" / package / name
    assert path.is_file() and os.access(path, os.X_OK), (
        f"ros2 run {package} {name}: no executable {path}"
    )
    return path


def test_install_tree_is_what_ros2_run_and_launch_expect(workspace: Workspace) -> None:
    env = workspace.sourced_env()
    nodes = package_prefix(env, "sac_eo_nodes")
    bridge = package_prefix(env, "sac_eo_sim_bridge")
    assert nodes == workspace.install / "sac_eo_nodes"
    assert bridge == workspace.install / "sac_eo_sim_bridge"
    for name in NODES_BINARIES:
        executable(env, "sac_eo_nodes", name)
    # colcon-ros-cargo finds workspace Rust packages by this second marker.
    assert (
        nodes / "share/ament_index/resource_index/rust_packages/sac_eo_nodes"
    ).is_file()
    assert (nodes / "share/sac_eo_nodes/package.xml").read_bytes() == (
        REPO_ROOT / "nodes/sac_eo_nodes/package.xml"
    ).read_bytes()
    share = nodes / "share/sac_eo_nodes"
    installed = sorted(
        str(path.relative_to(share))
        for folder in ("launch", "params")
        for path in (share / folder).rglob("*")
        if path.is_file()
    )
    assert installed == sorted(
        ["launch/sac_eo.launch.py"] + [f"params/{name}" for name in PARAMS_FILES]
    ), (
        f"{installed}: launch/ and params/ are installed by cargo-ament-build only when "
        "nodes/sac_eo_nodes/Cargo.toml has [package.metadata.ros] "
        'install_to_share = ["launch", "params"]'
    )
    # cargo-ament-build also installs the crate's source (for dependent Rust packages).
    assert (share / "rust" / "Cargo.toml").is_file()
    bridge_script = executable(env, "sac_eo_sim_bridge", "bridge")
    assert (bridge / "share/sac_eo_sim_bridge/package.xml").is_file()
    site = (
        bridge
        / "lib"
        / f"python{sys.version_info.major}.{sys.version_info.minor}"
        / "site-packages"
    )
    assert (site / "sim_bridge" / "cli.py").is_file()
    # setuptools' entry script resolves console script `bridge` through the installed metadata.
    assert "'console_scripts', 'bridge'" in bridge_script.read_text()
    entry_points = [
        path.read_text() for path in site.glob("sac_eo_sim_bridge*/entry_points.txt")
    ]
    assert entry_points and "bridge = sim_bridge.cli:main" in entry_points[0], (
        entry_points
    )
    # The sourced environment puts the installed copy first (not the venv's editable one).
    where = subprocess.run(
        [sys.executable, "-c", "import sim_bridge; print(sim_bridge.__file__)"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert Path(where).is_relative_to(site), where
    # The bridge's plain cargo siblings: libraries are checked, `bag` is installed.
    assert (workspace.install / "bags" / "bin" / "bag").is_file()


def test_launch_file_names_installed_executables(workspace: Workspace) -> None:
    """ros2 launch cannot run here (no launch_ros): check what it would resolve."""
    env = workspace.sourced_env()
    # The source file (that it is installed is the install tree test's business); what it names
    # must be installed.
    launch = REPO_ROOT / "nodes/sac_eo_nodes/launch/sac_eo.launch.py"
    tree = ast.parse(launch.read_text())
    calls = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            keywords = {
                k.arg: k.value.value
                for k in node.keywords
                if isinstance(k.value, ast.Constant)
            }
            if "executable" in keywords and "package" in keywords:
                calls[(keywords["package"], keywords["executable"])] = True
    assert set(calls) == {
        ("sac_eo_sim_bridge", "bridge"),
        ("sac_eo_nodes", "learner"),
        ("sac_eo_nodes", "bag_replay"),
    }
    for package, name in calls:
        executable(env, package, name)
    defaults = re.findall(r'"(\w+\.yaml)"', launch.read_text())
    for name in defaults:
        assert (
            package_prefix(env, "sac_eo_nodes") / "share/sac_eo_nodes/params" / name
        ).is_file()


def source_parameter_names() -> set[str]:
    """The learner's parameter names as the Rust source declares them."""
    learner = (REPO_ROOT / "nodes/sac_eo_nodes/src/learner/params.rs").read_text()
    constants = dict(re.findall(r'pub const (\w+): &str = "([\w.]+)";', learner))
    listed = re.search(
        r"pub const PARAMETERS: &\[&str\] = &\[(.*?)\];", learner, re.DOTALL
    ).group(1)
    names = {constants[name] for name in re.findall(r"\w+", listed)}
    config = (REPO_ROOT / "nodes/sac_eo/src/config.rs").read_text()
    fields = re.search(r"pub struct SacEoConfig \{(.*?)\n\}", config, re.DOTALL).group(
        1
    )
    names |= {
        f"sac.{field}" for field in re.findall(r"^\s*pub (\w+):", fields, re.MULTILINE)
    }
    return names


def documented_names(text: str) -> set[str]:
    """Parameter names in a params file, including commented-out `# name: value` examples."""
    names = set()
    prefix = ""
    for line in text.splitlines():
        match = re.match(r"^(\s*)(?:# )?(\w+):(.*)$", line)
        if not match or match.group(2) in ("learner", "ros__parameters"):
            continue
        indent, name, value = match.groups()
        if name == "sac" and not value.strip():
            prefix = "sac."
            continue
        if len(indent) <= 4:
            prefix = ""
        names.add(prefix + name)
    return names


def start(command: list, env: dict[str, str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [str(part) for part in command],
        env=env,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
    )


def stop(process: subprocess.Popen, timeout: float = 30) -> int:
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
    try:
        return process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        return process.wait()


def test_learner_yaml_documents_every_parameter_and_the_learner_accepts_it(
    workspace: Workspace, tmp_path: Path
) -> None:
    env = workspace.sourced_env()
    text = (REPO_ROOT / "nodes/sac_eo_nodes/params/learner.yaml").read_text()
    assert documented_names(text) == source_parameter_names()
    # Commented examples are valid too: uncommented, the learner takes the whole file.
    uncommented = re.sub(r"^(\s+)# (\w+: )", r"\1\2", text, flags=re.MULTILINE)
    uncommented = re.sub(
        r"^(\s+run_dir: ).*$",
        rf"\g<1>{tmp_path / 'run'}",
        uncommented,
        flags=re.MULTILINE,
    )
    uncommented = re.sub(
        r"^(\s+domain_id: ).*$", rf"\g<1>{DOMAIN_ID}", uncommented, flags=re.MULTILINE
    )
    params = tmp_path / "all.yaml"
    params.write_text(uncommented)
    learner = start(
        [
            executable(env, "sac_eo_nodes", "learner"),
            "--ros-args",
            "--params-file",
            params,
        ],
        env,
        tmp_path / "learner.log",
    )
    try:
        deadline = time.monotonic() + 30
        while (
            not (tmp_path / "run" / "metrics.csv").is_file()
            or learner.poll() is not None
        ):
            assert learner.poll() is None, (tmp_path / "learner.log").read_text()
            assert time.monotonic() < deadline, (tmp_path / "learner.log").read_text()
            time.sleep(0.2)
    finally:
        assert stop(learner) == 0, (tmp_path / "learner.log").read_text()
    resolved = YAML(typ="safe").load((tmp_path / "run" / "params.yaml").read_text())
    given = YAML(typ="safe").load(uncommented)
    assert (
        resolved["learner"]["ros__parameters"]["sac"]
        == given["learner"]["ros__parameters"]["sac"]
    )


def last_status(metrics: Path) -> dict[str, str]:
    lines = metrics.read_text().splitlines() if metrics.is_file() else []
    if len(lines) < 2:
        return {}
    return dict(zip(lines[0].split(","), lines[-1].split(","), strict=False))


def test_installed_bridge_and_learner_train_with_the_installed_params(
    workspace: Workspace, tmp_path: Path
) -> None:
    env = {**workspace.sourced_env(), "ROS_DOMAIN_ID": str(DOMAIN_ID)}
    params = (
        package_prefix(env, "sac_eo_nodes")
        / "share/sac_eo_nodes/params/quickstart.yaml"
    )
    run_dir = tmp_path / "run"
    learner_log, bridge_log = tmp_path / "learner.log", tmp_path / "bridge.log"
    learner = start(
        [
            executable(env, "sac_eo_nodes", "learner"),
            "--ros-args",
            "--params-file",
            params,
            "-p",
            f"run_dir:={run_dir}",
        ],
        env,
        learner_log,
    )
    # The entry script's shebang is the colcon venv's python, which has no MuJoCo: run the
    # installed script (and, through the sourced PYTHONPATH, the installed package) with this one.
    bridge = start(
        [
            sys.executable,
            executable(env, "sac_eo_sim_bridge", "bridge"),
            "--task",
            "point_mass-easy",
            "--num-envs",
            "2",
        ],
        env,
        bridge_log,
    )
    logs = lambda: (
        f"learner:\n{learner_log.read_text()}\nbridge:\n{bridge_log.read_text()}"
    )
    try:
        deadline = time.monotonic() + 120
        while True:
            status = last_status(run_dir / "metrics.csv")
            if (
                status.get("phase") == "training"
                and int(status.get("updates", 0)) >= 50
            ):
                break
            assert learner.poll() is None and bridge.poll() is None, logs()
            assert time.monotonic() < deadline, f"{status}\n{logs()}"
            time.sleep(0.5)
        echoed = subprocess.run(
            [
                executable(env, "sac_eo_nodes", "topic"),
                "echo",
                "/learner/status",
                "--json",
                "--once",
                "--timeout-s",
                "20",
            ],
            env=env,
            capture_output=True,
            text=True,
            check=False,
            timeout=60,
        )
        assert echoed.returncode == 0, echoed.stderr
        message = json.loads(echoed.stdout.splitlines()[0])["msg"]
        assert message["phase"] == "training" and message["env_steps"] > 200
    finally:
        learner_rc = stop(learner)
        bridge_rc = stop(bridge)
    assert learner_rc == 0 and bridge_rc == 0, logs()
    resolved = YAML(typ="safe").load((run_dir / "params.yaml").read_text())["learner"][
        "ros__parameters"
    ]
    given = YAML(typ="safe").load(params.read_text())["learner"]["ros__parameters"]
    assert resolved["sac"] == given["sac"]
    assert resolved["run_dir"] == str(run_dir)
    assert (
        resolved["expert_topic"] is True and resolved["checkpoint_with_replay"] is False
    )
    assert "checkpoint in" in learner_log.read_text()
