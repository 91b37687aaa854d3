"""The harness's DDS domain locks: pairs side by side, in one benchmark or in several, never share
a domain (two pairs on one domain take each other's transitions and actions)."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from pathlib import Path

import learning_benchmark
import pytest
from learning_benchmark import DOMAINS_TRIED, NoFreeDomain, reserved_domain

HOLD_ONE = """
import sys
import learning_benchmark
from pathlib import Path
learning_benchmark.DOMAIN_LOCKS = Path(sys.argv[1])
with learning_benchmark.reserved_domain(200) as domain:
    print(domain, flush=True)
    sys.stdin.readline()
"""


@pytest.fixture
def locks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setattr(learning_benchmark, "DOMAIN_LOCKS", tmp_path)
    return tmp_path


def test_another_process_keeps_its_domain_until_it_exits(locks: Path) -> None:
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_ONE, str(locks)],
        cwd=Path(learning_benchmark.__file__).parent,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline() == "200\n"
        with reserved_domain(200) as first, reserved_domain(200) as second:
            assert (first, second) == (201, 202)
        with reserved_domain(200) as again:
            assert again == 201
    finally:
        holder.communicate("\n", timeout=30)
    with reserved_domain(200) as freed:
        assert freed == 200


def test_all_domains_held_is_an_error_naming_them(locks: Path) -> None:
    with contextlib.ExitStack() as stack:
        held = [stack.enter_context(reserved_domain(100)) for _ in range(DOMAINS_TRIED)]
        assert held == list(range(100, 100 + DOMAINS_TRIED))
        with (
            pytest.raises(NoFreeDomain, match=r"domains 100\.\.119 all held"),
            reserved_domain(100),
        ):
            pass
