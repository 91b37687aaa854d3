import os
import sys
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1]
REPO_ROOT = PACKAGE_DIR.parent
MSG_DIR = REPO_ROOT / "msgs" / "msg"

os.environ.setdefault("MUJOCO_GL", "disable")


@pytest.fixture
def bridge_env():
    """Environment for child processes: the package importable, rendering off."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(PACKAGE_DIR), env.get("PYTHONPATH")]))
    env["MUJOCO_GL"] = "disable"
    env.pop("ROS_DOMAIN_ID", None)
    return env


@pytest.fixture
def python():
    return sys.executable
