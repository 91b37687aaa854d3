"""Shared fixtures for the cross-language tests: locating the project's Rust binaries."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def cargo_target_dir() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", REPO_ROOT / "target"))


def cargo_bin(package: str, binary: str) -> Path:
    """Builds (debug profile; a no-op when up to date) and returns the path of a workspace binary."""
    subprocess.run(
        ["cargo", "build", "--quiet", "-p", package, "--bin", binary],
        cwd=REPO_ROOT,
        check=True,
    )
    path = cargo_target_dir() / "debug" / binary
    assert path.is_file(), f"cargo built {package}/{binary} but {path} does not exist"
    return path


def cargo_example(package: str, example: str) -> Path:
    """Builds (debug profile) and returns the path of a workspace example, as `cargo_bin`."""
    subprocess.run(
        ["cargo", "build", "--quiet", "-p", package, "--example", example],
        cwd=REPO_ROOT,
        check=True,
    )
    path = cargo_target_dir() / "debug" / "examples" / example
    assert path.is_file(), (
        f"cargo built {package}'s example {example} but {path} does not exist"
    )
    return path


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT
