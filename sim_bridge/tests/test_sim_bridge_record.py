"""Expert controllers reach good returns; recorded bags read back identically with independent readers."""

import json
import subprocess
import sys

import pytest
from bridge_testing import child_env, rust_binary
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from ruamel.yaml import YAML

from sim_bridge.envs import Env
from sim_bridge.experts import UnknownControllerError, make_controller, rollout
from sim_bridge.record import record_expert

# Two episodes each, seed 0. A uniform random policy scores 0-1, 313-325, 7-37, 0, 0-216, 22-98
# and 0 here.
GOOD_RETURNS = {
    ("point_mass-easy", "pd"): 800.0,
    ("cartpole-balance", "lqr"): 990.0,
    ("cartpole-swingup", "swingup"): 800.0,
    ("cartpole-balance_sparse", "lqr"): 990.0,
    ("cartpole-swingup_sparse", "swingup"): 700.0,
    ("pendulum-swingup", "energy"): 800.0,
    ("reacher-easy", "ik"): 950.0,
}


@pytest.mark.parametrize(("task", "controller"), list(GOOD_RETURNS), ids=lambda v: str(v))
def test_classical_experts_are_good(task, controller):
    env = Env(task, 0)
    act = make_controller(controller, env)
    returns = [rollout(env, act)[1] for _ in range(2)]
    assert min(returns) >= GOOD_RETURNS[(task, controller)], returns


def custom_data(bag) -> dict:
    # rosbags 0.11 parses custom_data but does not expose it: read metadata.yaml directly.
    metadata = YAML(typ="safe").load((bag / "metadata.yaml").read_text())
    return metadata["rosbag2_bagfile_information"]["custom_data"]


def expected_episodes(task: str, controller: str, seed: int, episodes: int):
    env = Env(task, seed)
    act = make_controller(controller, env)
    return [rollout(env, act)[:2] for _ in range(episodes)]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A bag recorded by the CLI in a child process, and what a local replay says it must hold."""
    bag = tmp_path_factory.mktemp("record") / "expert"
    result = subprocess.run(
        [
            *(sys.executable, "-m", "sim_bridge", "record", "--task", "point_mass-easy"),
            *("--episodes", "2", "--seed", "7", "--output", str(bag), "--json"),
        ],
        env=child_env(),
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    expected = expected_episodes("point_mass-easy", "pd", seed=7, episodes=2)
    states = [
        (episode, step, state.tolist(), step == len(episode_states) - 1)
        for episode, (episode_states, _) in enumerate(expected)
        for step, state in enumerate(episode_states)
    ]
    returns = [(e, len(s) - 1, ret) for e, (s, ret) in enumerate(expected)]
    return bag, summary, states, returns


def test_bag_reads_back_with_rosbags(recorded):
    bag, summary, expected_states, expected_returns = recorded
    assert summary["expert_returns"] == [ret for _, _, ret in expected_returns]
    states, returns = [], []
    custom = custom_data(bag)
    with AnyReader([bag]) as reader:
        assert json.loads(custom["sac_eo.expert_returns"]) == summary["expert_returns"]
        assert custom["sac_eo.task"] == "point_mass-easy" and custom["sac_eo.controller"] == "pd"
        names = list(Env("point_mass-easy", 0).spec.observation_names)
        assert json.loads(custom["sac_eo.observation_names"]) == names
        for connection, timestamp, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            assert timestamp == message.header.stamp.sec * 10**9 + message.header.stamp.nanosec
            if connection.topic == "/expert/state":
                assert connection.msgtype == "sac_eo_msgs/msg/ExpertState"
                states.append((message.episode, message.step, message.state.tolist(), message.terminal))
            else:
                assert connection.topic == "/expert/episode_return"
                assert connection.msgtype == "sac_eo_msgs/msg/EpisodeReturn"
                returns.append((message.episode, message.length, message.episode_return))
    assert states == expected_states
    assert returns == expected_returns


def test_bag_reads_back_with_mcap_ros2(recorded):
    """The mcap library with its own ros2msg decoder, independent of rosbags."""
    bag, _, expected_states, expected_returns = recorded
    [mcap_file] = bag.glob("*.mcap")
    with mcap_file.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        messages = [(channel.topic, decoded) for _, channel, _, decoded in reader.iter_decoded_messages()]
    states = [
        (m.episode, m.step, list(m.state), m.terminal) for topic, m in messages if topic == "/expert/state"
    ]
    returns = [
        (m.episode, m.length, m.episode_return) for topic, m in messages if topic == "/expert/episode_return"
    ]
    assert states == expected_states
    assert returns == expected_returns


def test_bag_reads_back_with_the_bag_tool(recorded):
    """The project's Rust `bag echo --json`, when it builds (it is developed in parallel)."""
    bag, _, expected_states, expected_returns = recorded
    tool, why_not = rust_binary("bags", "bag", "SAC_EO_BAG_TOOL")
    if tool is None:
        print(why_not)
        pytest.skip(why_not)
    echo = subprocess.run(
        [tool, "echo", str(bag), "--json"], capture_output=True, text=True, check=True, timeout=120
    )
    lines = [json.loads(line) for line in echo.stdout.splitlines()]
    states = [
        (m["msg"]["episode"], m["msg"]["step"], m["msg"]["state"], m["msg"]["terminal"])
        for m in lines
        if m["topic"] == "/expert/state"
    ]
    returns = [
        (m["msg"]["episode"], m["msg"]["length"], m["msg"]["episode_return"])
        for m in lines
        if m["topic"] == "/expert/episode_return"
    ]
    assert states == expected_states
    assert returns == expected_returns


def test_stopped_recording_keeps_only_whole_episodes(tmp_path):
    bag = tmp_path / "stopped"
    stop_after = {"calls": 0}

    def stop_in_second_episode():
        stop_after["calls"] += 1
        return stop_after["calls"] > 1500  # episode 0 has 1000 steps

    recorded = record_expert("point_mass-easy", "pd", 5, 0, bag, stop_in_second_episode)
    assert len(recorded) == 1
    returns = json.loads(custom_data(bag)["sac_eo.expert_returns"])
    assert returns == [recorded[0].episode_return]
    with AnyReader([bag]) as reader:
        steps = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    states = [s for s in steps if hasattr(s, "state")]
    assert len(states) == 1001 and {s.episode for s in states} == {0}
    assert states[-1].terminal


def test_policy_hook_records_the_policys_states(tmp_path):
    bag = tmp_path / "policy"
    [episode] = record_expert("reacher-easy", "bridge_testing:constant_policy", 1, 2, bag)
    env = Env("reacher-easy", 2)
    action = env.spec.action_low + 0.3 * (env.spec.action_high - env.spec.action_low)
    expected = [env.reset()] + [env.step(action).observation for _ in range(1000)]
    with AnyReader([bag]) as reader:
        states = [
            reader.deserialize(raw, c.msgtype).state.tolist()
            for c, _, raw in reader.messages()
            if c.topic == "/expert/state"
        ]
    assert states == [s.tolist() for s in expected] == [s.tolist() for s in episode.states]
    assert custom_data(bag)["sac_eo.controller"] == "bridge_testing:constant_policy"


def test_unknown_controllers_are_clear_errors():
    env = Env("point_mass-easy", 0)
    with pytest.raises(UnknownControllerError, match="controller 'lqr' is for cartpole-balance"):
        make_controller("lqr", env)
    with pytest.raises(UnknownControllerError, match="cannot load policy factory 'no_such_module:f'"):
        make_controller("no_such_module:f", env)
