"""Bridge and learner find each other again after being stopped (SIGSTOP) and continued (SIGCONT),
as on a machine that pauses: real processes, real DDS on loopback.

Two stalls in one run, each followed by a bound on the time until the learner's actions step the
bridge again (the bridge's --echo lines of accepted actions, read from its log):
1. only the learner, 3 s (shorter than every lease): RustDDS 0.15.1's threads ended on the EINTR
   epoll_wait returns after a stop (fixed in third_party/rustdds);
2. only the learner, 12 s (longer than the bridge's 10 s Cyclone lease): on waking, RustDDS
   checked the leases before reading the bridge's queued liveliness messages and dropped the bridge
   for good (fixed in third_party/rustdds: leases restart after a pause);
3. only the bridge, 20 s (past its lease, within the learner's 50 s): the learner drops the
   bridge, the bridge still knows the learner and repeats its SPDP announcement unchanged, which
   RustDDS's SPDP reader does not deliver twice, so the learner never found it again (fixed in
   third_party/rustdds: such a life sign brings the participant and its endpoints back). The
   multi-host test's cable pulled for 20 s is the same case.
Both processes stopped past the lease is not covered: the bridge's rejoin for that broke the
shared-domain bridge tests and was taken out again.

A learner started before its bridge waits quietly: ros2-client logged an error for every
matched-reader count asked of a writer that had never matched one, some 900 lines a second while
the learner waited (and a few hundred at every start).

Domain ids 36 and 37 belong to these tests.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

from conftest import cargo_bin
from e2e_support import Child, bridge_command, learner_command

DOMAIN_ID = 36
WAITING_DOMAIN_ID = 37
TASK = "cartpole-balance"
PARAMS = {
    "sac.hidden": 32,
    "sac.batch_size": 32,
    "sac.expert_batch_size": 32,
    "sac.model_batch_size": 32,
    "sac.model_epochs": 1,
    "sac.learning_starts": 200,
    "sac.random_steps": 200,
    "sac.threads": 1,
    "eval_interval_steps": 0,
}
RESUME_BOUND_S = 20.0
# Accepted actions that count as "stepping again" (more than a burst of queued ones).
RESUMED_STEPS = 100


class AcceptedActions:
    """Counts the bridge's --echo lines of accepted actions, reading only what its log gained."""

    def __init__(self, bridge: Child):
        self.bridge = bridge
        self.count = 0
        self._offset = 0
        self._partial = b""

    def poll(self) -> int:
        with self.bridge.log.open("rb") as log:
            log.seek(self._offset)
            chunk = log.read()
        self._offset += len(chunk)
        lines = (self._partial + chunk).split(b"\n")
        self._partial = lines.pop()
        self.count += sum(b'"accepted": true' in line for line in lines)
        return self.count


def wait_for_steps(
    actions: AcceptedActions, gain: int, timeout_s: float, what: str, alive: tuple
) -> float:
    """Seconds until the bridge accepted gain more actions; fails naming what it waited for."""
    started = time.monotonic()
    target = actions.poll() + gain
    while actions.poll() < target:
        for child in alive:
            assert child.alive(), (
                f"{child.name} exited while waiting for {what}:\n{child.text()[-3000:]}"
            )
        elapsed = time.monotonic() - started
        assert elapsed < timeout_s, (
            f"no {what} within {timeout_s} s ({actions.count} accepted actions, wanted {target})\n"
            + "\n".join(f"--- {c.name}\n{c.text()[-2000:]}" for c in alive)
        )
        time.sleep(0.2)
    return time.monotonic() - started


def stall(children: tuple, seconds: float) -> None:
    for child in children:
        child.process.send_signal(signal.SIGSTOP)
    try:
        time.sleep(seconds)
    finally:
        for child in children:
            child.process.send_signal(signal.SIGCONT)


def test_steps_resume_after_a_stop_and_continue(tmp_path: Path):
    learner_binary = cargo_bin("sac_eo_nodes", "learner")
    run_dir = tmp_path / "run"
    learner = Child(
        "learner", learner_command(learner_binary, run_dir, DOMAIN_ID, PARAMS), tmp_path
    )
    bridge_args = ("--echo", "--action-timeout", 30)
    bridge = Child(
        "bridge", bridge_command(TASK, DOMAIN_ID, 1, 0, *bridge_args), tmp_path
    )
    both = (bridge, learner)
    try:
        actions = AcceptedActions(bridge)
        wait_for_steps(actions, 200, 90, "stepping at start-up", both)

        stall((learner,), 3.0)
        resumed_s = wait_for_steps(
            actions,
            RESUMED_STEPS,
            RESUME_BOUND_S,
            "steps after the learner's 3 s stop",
            both,
        )
        print(f"learner stopped 3 s: stepping again {resumed_s:.1f} s after SIGCONT")

        stall((learner,), 12.0)
        resumed_s = wait_for_steps(
            actions,
            RESUMED_STEPS,
            RESUME_BOUND_S,
            "steps after the learner's 12 s stop",
            both,
        )
        print(f"learner stopped 12 s: stepping again {resumed_s:.1f} s after SIGCONT")

        stall((bridge,), 20.0)
        resumed_s = wait_for_steps(
            actions,
            RESUMED_STEPS,
            RESUME_BOUND_S,
            "steps after the bridge's 20 s stop",
            both,
        )
        print(f"bridge stopped 20 s: stepping again {resumed_s:.1f} s after SIGCONT")

        assert learner.stop(signal.SIGINT, timeout_s=60) == 0, learner.text()[-3000:]
        assert bridge.stop(signal.SIGINT, timeout_s=30) == 0, bridge.text()[-3000:]
        assert "poll failed" not in learner.text(), learner.text()[-3000:]
    finally:
        for child in both:
            child.kill()


def test_a_learner_waiting_for_its_bridge_logs_no_errors(tmp_path: Path):
    learner_binary = cargo_bin("sac_eo_nodes", "learner")
    learner = Child(
        "learner",
        learner_command(learner_binary, tmp_path / "run", WAITING_DOMAIN_ID, PARAMS),
        tmp_path,
    )
    bridge = None
    try:
        time.sleep(3.0)
        assert learner.alive(), learner.text()[-3000:]
        assert "ERROR" not in learner.text(), learner.text()[-3000:]
        bridge = Child(
            "bridge",
            bridge_command(TASK, WAITING_DOMAIN_ID, 1, 0, "--echo"),
            tmp_path,
        )
        wait_for_steps(AcceptedActions(bridge), 50, 90, "stepping", (bridge, learner))
        assert learner.stop(signal.SIGINT, timeout_s=60) == 0, learner.text()[-3000:]
        assert "ERROR" not in learner.text(), learner.text()[-3000:]
    finally:
        for child in (learner, bridge):
            if child is not None:
                child.kill()
