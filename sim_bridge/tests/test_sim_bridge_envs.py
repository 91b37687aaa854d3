"""The tasks' flat observations, their names and bounds, and seeding."""

import numpy as np
import pytest

from sim_bridge.envs import CHEAP_TASKS, PAPER_TASKS, TASKS, Env, UnknownTaskError


def test_task_lists():
    assert set(PAPER_TASKS) == {
        "cheetah-run",
        "hopper-hop",
        "hopper-stand",
        "walker-run",
        "walker-walk",
        "walker-stand",
    }
    assert set(CHEAP_TASKS) >= {"point_mass-easy", "cartpole-balance", "cartpole-swingup", "reacher-easy"}
    assert "pendulum-swingup" in CHEAP_TASKS


@pytest.mark.parametrize("task", TASKS)
def test_flat_observation_matches_its_names_and_bounds(task):
    env = Env(task, 0)
    spec = env.spec
    observation = env.reset()
    assert observation.dtype == np.float64 and observation.shape == (spec.observation_size,)
    assert len(set(spec.observation_names)) == spec.observation_size
    assert spec.action_low.shape == spec.action_high.shape == (spec.action_size,)
    assert np.all(spec.action_low < spec.action_high)
    assert spec.episode_length == 1000 and spec.control_timestep > 0
    result = env.step(env.clip(np.full(spec.action_size, 5.0)))
    assert result.observation.shape == observation.shape and np.isfinite(result.reward)


def test_walker_order_is_dm_controls():
    names = Env("walker-walk", 0).spec.observation_names
    assert names == (
        *(f"orientations[{i}]" for i in range(14)),
        "height",
        *(f"velocity[{i}]" for i in range(9)),
    )


def test_observation_concatenates_the_dict_in_order():
    env = Env("reacher-easy", 3)
    flat = env.reset()
    raw = env._env.physics  # the same state, read through dm_control's own observation
    dm_observation = env._env.task.get_observation(raw)
    assert list(dm_observation) == ["position", "to_target", "velocity"]
    assert flat.tolist() == np.concatenate([dm_observation[k] for k in dm_observation]).tolist()


def test_seeds_make_runs_reproducible_and_distinct():
    first, again, other = Env("cartpole-swingup", 1), Env("cartpole-swingup", 1), Env("cartpole-swingup", 2)
    assert first.reset().tolist() == again.reset().tolist()
    assert first.reset().tolist() != other.reset().tolist()


def test_clip_and_unknown_task():
    env = Env("point_mass-easy", 0)
    assert env.clip([3.0, -0.5]).tolist() == [1.0, -0.5]
    with pytest.raises(UnknownTaskError, match="unknown task 'walker-fly'"):
        Env("walker-fly", 0)
