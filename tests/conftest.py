"""Shared fixtures for the cross-language tests: locating the project's Rust binaries."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def cargo_target_dir() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", REPO_ROOT / "target"))


def _cargo_built(package: str, target: list[str], path: Path) -> Path:
    """Builds one target of a package (debug profile; a no-op when up to date), checks `path`."""
    subprocess.run(
        ["cargo", "build", "--quiet", "-p", package, *target],
        cwd=REPO_ROOT,
        check=True,
    )
    assert path.is_file(), (
        f"cargo built {package} {' '.join(target)} but {path} does not exist"
    )
    return path


def cargo_bin(package: str, binary: str) -> Path:
    """Builds (debug profile) and returns the path of a workspace binary."""
    return _cargo_built(
        package, ["--bin", binary], cargo_target_dir() / "debug" / binary
    )


def cargo_example(package: str, example: str) -> Path:
    """Builds (debug profile) and returns the path of a workspace example."""
    return _cargo_built(
        package,
        ["--example", example],
        cargo_target_dir() / "debug" / "examples" / example,
    )


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT
