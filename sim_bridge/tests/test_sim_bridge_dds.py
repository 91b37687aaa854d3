"""The bridge in its own process, driven over real DDS on loopback by a scripted learner.

Every test uses its own domain id (10-15, 17, 18) so that other DDS users of this machine stay invisible.
Observations are compared exactly with a local dm_control env of the same task and seed: MuJoCo is
deterministic, so this shows which actions the bridge applied, and that rejected ones applied none.
"""

import math
import signal
import time

import numpy as np
import pytest
from bridge_testing import BridgeProcess, ScriptedLearner

from sim_bridge import msgs
from sim_bridge.bridge import TOPIC_ENV_SPEC, seed_of
from sim_bridge.envs import Env
from sim_bridge.responder import probe_action
from sim_bridge.transport import DdsSettings, Qos
from sim_bridge.transport.cyclone import CycloneTransport

TASK = "point_mass-easy"


@pytest.fixture
def run(request):
    """Starts a bridge and a learner on a domain; kills leftovers whatever the test did."""
    started = []

    def start(domain_id: int, *bridge_args: str):
        bridge = BridgeProcess("--task", TASK, "--domain-id", str(domain_id), *bridge_args)
        learner = ScriptedLearner(domain_id)
        started.append((bridge, learner))
        return bridge, learner

    yield start
    for bridge, learner in started:
        bridge.kill()
        learner.close()


def replay(task: str, seed: int, actions) -> list[np.ndarray]:
    """Observations of a local env: the reset one, then one after each action."""
    env = Env(task, seed)
    observations = [env.reset()]
    observations += [env.step(env.clip(a)).observation for a in actions]
    return observations


def test_spec_steps_and_episode_boundary(run):
    bridge, learner = run(10, "--num-envs", "2", "--seed", "3", "--first-env-id", "5")
    learner.wait_until(lambda: learner.specs, what="EnvSpec")
    spec = learner.specs[-1]
    local = Env(TASK, 0).spec
    assert (spec.task, spec.first_env_id, spec.num_envs, spec.seed) == (TASK, 5, 2, 3)
    assert spec.observation_names == list(local.observation_names)
    assert spec.observation_names == ["position[0]", "position[1]", "velocity[0]", "velocity[1]"]
    assert spec.observation_size == 4 and spec.action_size == 2
    assert spec.action_low == [-1.0, -1.0] and spec.action_high == [1.0, 1.0]
    assert spec.episode_length == 1000 and spec.control_timestep == pytest.approx(0.02)

    first = {o.env_id: o for o in learner.wait_observations(2)}
    assert sorted(first) == [5, 6] and all(o.episode == 0 for o in first.values())

    # env 5 runs a whole episode; env 6 takes 3 steps. Actions go beyond the bounds: clipped.
    actions = {
        env_id: [
            2.0 * np.array(probe_action(spec.action_low, spec.action_high, env_id, k)) for k in range(1000)
        ]
        for env_id in (5, 6)
    }
    for env_id in (5, 6):
        learner.act(env_id, 0, 0, actions[env_id][0])
    steps_wanted = {5: 1000, 6: 3}
    done = {5: 0, 6: 0}

    def answer_all():
        for transition in learner.transitions[sum(done.values()) :]:
            done[transition.env_id] += 1
            step = transition.step + 1
            if step < steps_wanted[transition.env_id]:
                learner.act(transition.env_id, 0, step, actions[transition.env_id][step])
        return done == steps_wanted

    learner.wait_until(answer_all, timeout_s=60, what="1003 transitions")
    learner.wait_until(lambda: len(learner.observations) >= 3, what="the episode 1 observation")
    learner.quiet_for(0.3)
    summary = bridge.stop()

    for env_id in (5, 6):
        transitions = [t for t in learner.transitions if t.env_id == env_id]
        n = steps_wanted[env_id]
        assert [t.step for t in transitions] == list(range(n))
        expected = replay(TASK, seed_of(3, env_id), actions[env_id][:n])
        assert first[env_id].observation == expected[0].tolist()
        for k, transition in enumerate(transitions):
            assert transition.episode == 0
            assert transition.observation == expected[k].tolist()
            assert transition.action == np.clip(actions[env_id][k], -1, 1).tolist()
            assert transition.next_observation == expected[k + 1].tolist()
            assert not transition.terminal and not transition.fallback_action
            assert transition.truncated == (k == 999)
            assert 0.0 <= transition.reward <= 1.0
    assert [(o.env_id, o.episode) for o in learner.observations[2:]] == [(5, 1)]
    assert summary["steps"] == 1003 and summary["episodes_finished"] == 1
    assert summary["timeouts"] == 0
    assert all(summary[k] == 0 for k in summary if k.startswith("rejected_"))


def test_bad_actions_are_counted_and_never_step(run):
    bridge, learner = run(11, "--seed", "1")
    [observation] = learner.wait_observations(1)
    good = [0.25, -0.5]
    learner.act(0, 0, 0, [0.1, 0.2, 0.3])  # wrong length
    learner.act(0, 0, 0, [])  # wrong length
    learner.act(0, 0, 0, [math.nan, 0.0])  # non-finite
    learner.act(0, 0, 0, [0.0, math.inf])  # non-finite
    learner.act(0, 0, 0, [-math.inf, 0.0])  # non-finite
    learner.act(1, 0, 0, good)  # unknown env
    learner.act(4_000_000_000, 0, 0, good)  # unknown env
    learner.act(0, 0, 5, good)  # stale: future step
    learner.act(0, 1, 0, good)  # stale: other episode
    learner.quiet_for(0.5)
    assert learner.transitions == [], "a rejected action stepped the env"
    learner.act(0, 0, 0, good)
    [transition] = learner.wait_transitions(1)
    learner.act(0, 0, 0, good)  # stale: already answered
    learner.quiet_for(0.5)
    summary = bridge.stop()

    expected = replay(TASK, seed_of(1, 0), [good])
    assert observation.observation == expected[0].tolist()
    assert (transition.step, transition.action) == (0, good)
    assert transition.observation == expected[0].tolist()
    assert transition.next_observation == expected[1].tolist()
    assert len(learner.transitions) == 1
    assert summary["steps"] == 1
    assert summary["rejected_wrong_size"] == 2
    assert summary["rejected_non_finite"] == 3
    assert summary["rejected_unknown_env"] == 2
    assert summary["rejected_stale"] == 3
    assert "rejected action (non_finite)" in bridge.stderr


@pytest.mark.parametrize(("domain_id", "fallback"), [(12, "hold"), (13, "zero")])
def test_timeout_fallback_steps_and_is_marked(run, domain_id, fallback):
    bridge, learner = run(domain_id, "--action-timeout", "0.3", "--fallback", fallback)
    learner.wait_observations(1)
    first_action = [0.5, -0.75]
    learner.act(0, 0, 0, first_action)
    learner.wait_transitions(3, timeout_s=10)  # two more by fallback, 0.3 s apart
    summary = bridge.stop()
    answered, *fallbacks = learner.transitions[:3]
    assert (answered.action, answered.fallback_action) == (first_action, False)
    expected_action = first_action if fallback == "hold" else [0.0, 0.0]
    for k, transition in enumerate(fallbacks, start=1):
        assert (transition.step, transition.action, transition.fallback_action) == (k, expected_action, True)
    assert summary["timeouts"] >= 2 and summary["fallback_steps"] == summary["timeouts"]
    assert summary["steps"] == 1 + summary["fallback_steps"]


def test_wait_fallback_and_learner_restart(run):
    bridge, first = run(14, "--action-timeout", "0.2", "--fallback", "wait", "--seed", "2")
    first.wait_observations(1)
    for step in range(3):
        first.act(0, 0, step, [0.1 * step, 0.2])
        first.wait_transitions(step + 1)
    first.quiet_for(0.6)  # timeout passes: "wait" steps nothing
    assert len(first.transitions) == 3
    first.act(0, 0, 3, [0.3, 0.2])
    [*_, late] = first.wait_transitions(4)
    assert (late.step, late.fallback_action) == (3, False)
    first.close()  # the learner goes away mid-episode

    second = ScriptedLearner(14)
    try:
        [restart] = second.wait_observations(1)
        assert (restart.env_id, restart.episode) == (0, 1), (
            "a mid-episode learner restart starts a new episode"
        )
        second.act(0, 1, 0, [0.0, 0.0])
        [transition] = second.wait_transitions(1)
        assert (transition.episode, transition.step, transition.observation) == (1, 0, restart.observation)
        summary = bridge.stop()
    finally:
        second.close()
    assert summary["timeouts"] >= 1 and summary["fallback_steps"] == 0
    assert summary["learner_arrivals"] == 2 and summary["restarted_episodes"] == 1
    assert summary["steps"] == 5


def test_sigterm_truncates_the_running_episodes(run):
    bridge, learner = run(15, "--num-envs", "2", "--stop-grace", "5")
    learner.wait_observations(2)
    for env_id in (0, 1):
        learner.act(env_id, 0, 0, [0.0, 0.0])
    learner.wait_transitions(2)
    bridge.send(signal.SIGTERM)
    learner.quiet_for(0.5)
    for env_id in (0, 1):
        learner.act(env_id, 0, 1, [0.0, 0.0])
    learner.wait_transitions(4)
    summary = bridge.wait_summary(timeout_s=10)
    last = {t.env_id: t for t in learner.transitions[2:]}
    assert sorted(last) == [0, 1]
    assert all(t.step == 1 and t.truncated and not t.terminal for t in last.values())
    assert len(learner.observations) == 2, "no reset after the stop"
    assert summary["steps"] == 4 and summary["episodes_finished"] == 2


def test_two_bridges_share_a_domain_with_disjoint_env_ids(run):
    first, learner = run(17, "--num-envs", "2", "--first-env-id", "0")
    second = BridgeProcess("--task", TASK, "--domain-id", "17", "--num-envs", "2", "--first-env-id", "2")
    try:
        learner.wait_until(lambda: len(learner.specs) >= 2, what="both EnvSpecs")
        learner.wait_observations(4)
        learner.quiet_for(0.5)
        assert sorted(o.env_id for o in learner.observations) == [0, 1, 2, 3]
        for step in range(3):
            for env_id in range(4):
                learner.act(env_id, 0, step, [0.1 * env_id, -0.2])
            learner.wait_transitions(4 * (step + 1))
        learner.act(9, 0, 0, [0.0, 0.0])
        learner.quiet_for(0.5)
        summaries = [first.stop(), second.stop()]
    finally:
        second.kill()
    assert sorted((t.env_id, t.step) for t in learner.transitions) == [
        (e, s) for e in range(4) for s in range(3)
    ]
    for summary in summaries:
        assert summary["steps"] == 6
        assert summary["ignored_other_bridge"] == 6
        assert summary["rejected_unknown_env"] == 1
        assert summary["rejected_stale"] == 0


def test_a_latched_reader_keeps_each_writers_sample():
    """Two bridges' EnvSpecs that arrive before the reader takes any are both read.

    The message has no key: a keep-last-1 reader would keep one sample of both writers together.
    """
    transport = CycloneTransport(DdsSettings(domain_id=18))
    try:
        reader = transport.subscription(TOPIC_ENV_SPEC, msgs.EnvSpec, Qos.LATCHED)
        writers = [transport.publisher(TOPIC_ENV_SPEC, msgs.EnvSpec, Qos.LATCHED) for _ in range(2)]
        for bridge_id, writer in enumerate(writers):
            writer.publish(msgs.EnvSpec(bridge_id=f"bridge-{bridge_id}", first_env_id=2 * bridge_id))
        deadline = time.monotonic() + 20.0
        while reader.publisher_count() < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # both samples delivered (transient local) before the first take
        assert sorted(s.first_env_id for s in reader.take()) == [0, 2]
    finally:
        transport.close()
