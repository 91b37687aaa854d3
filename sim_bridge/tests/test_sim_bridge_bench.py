"""The benchmark command runs end to end and keeps its output contract (speed is not judged here)."""

import json
import subprocess
import sys

from bridge_testing import child_env


def test_bench_prints_table_and_json_last_line():
    result = subprocess.run(
        [
            *(sys.executable, "-m", "sim_bridge", "bench", "--task", "point_mass-easy"),
            *("--num-envs", "2", "--seconds", "1", "--json", "--domain-id", "18"),
        ],
        env=child_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert lines[0].split() == ["task", "envs", "dds", "steps/s", "raw", "steps/s", "dds/raw"]
    assert lines[1].split()[:2] == ["point_mass-easy", "2"]
    last = json.loads(lines[-1])
    assert set(last) == {"dds_steps_per_s", "raw_steps_per_s"}
    assert last["dds_steps_per_s"] > 0 and last["raw_steps_per_s"] > 0
