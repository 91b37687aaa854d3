"""dm_control suite tasks with flat observations.

A task is named ``domain-task`` (``walker-walk``, ``point_mass-easy``). The observation vector
concatenates the entries of dm_control's observation dict in the order the task defines them
(dm_control returns an OrderedDict whose order is fixed per task), each entry flattened in C
order. ``EnvSpec.observation_names`` has one name per element: ``key`` for a scalar entry,
``key[i]`` for element i of a vector entry (``key[i,j]`` for matrices).
"""

import os
from dataclasses import dataclass

import numpy as np

# dm_control picks an OpenGL backend at import; the bridge never renders.
os.environ.setdefault("MUJOCO_GL", "disable")

from dm_control import suite

PAPER_TASKS = (
    "cheetah-run",
    "hopper-hop",
    "hopper-stand",
    "walker-run",
    "walker-walk",
    "walker-stand",
)
CHEAP_TASKS = (
    "point_mass-easy",
    "cartpole-balance",
    "cartpole-swingup",
    "reacher-easy",
    "pendulum-swingup",
    "cartpole-balance_sparse",
    "cartpole-swingup_sparse",
)
TASKS = PAPER_TASKS + CHEAP_TASKS


class UnknownTaskError(ValueError):
    pass


@dataclass(frozen=True)
class TaskSpec:
    task: str
    observation_names: tuple[str, ...]
    action_low: np.ndarray
    action_high: np.ndarray
    episode_length: int
    control_timestep: float

    @property
    def observation_size(self) -> int:
        return len(self.observation_names)

    @property
    def action_size(self) -> int:
        return len(self.action_low)


@dataclass(frozen=True)
class StepResult:
    observation: np.ndarray
    reward: float
    terminal: bool
    truncated: bool


def split_task(task: str) -> tuple[str, str]:
    if task not in TASKS:
        raise UnknownTaskError(f"unknown task {task!r}; known tasks: {', '.join(TASKS)}")
    domain, name = task.split("-", 1)
    return domain, name


def _element_names(key: str, shape: tuple[int, ...]) -> list[str]:
    if shape == ():
        return [key]
    return [f"{key}[{','.join(map(str, index))}]" for index in np.ndindex(*shape)]


class Env:
    """One dm_control task instance with a flat float64 observation."""

    def __init__(self, task: str, seed: int):
        domain, name = split_task(task)
        self._env = suite.load(domain, name, task_kwargs={"random": seed})
        obs_spec = self._env.observation_spec()
        self._keys = tuple(obs_spec)
        names = [n for key in self._keys for n in _element_names(key, obs_spec[key].shape)]
        action_spec = self._env.action_spec()
        self.spec = TaskSpec(
            task=task,
            observation_names=tuple(names),
            action_low=np.asarray(action_spec.minimum, dtype=np.float64).copy(),
            action_high=np.asarray(action_spec.maximum, dtype=np.float64).copy(),
            episode_length=int(self._env._step_limit),
            control_timestep=float(self._env.control_timestep()),
        )
        self.steps = 0

    @property
    def physics(self):
        return self._env.physics

    def _flatten(self, observation) -> np.ndarray:
        return np.concatenate([np.asarray(observation[key], dtype=np.float64).ravel() for key in self._keys])

    def reset(self) -> np.ndarray:
        self.steps = 0
        return self._flatten(self._env.reset().observation)

    def clip(self, action) -> np.ndarray:
        return np.clip(np.asarray(action, dtype=np.float64), self.spec.action_low, self.spec.action_high)

    def step(self, action: np.ndarray) -> StepResult:
        """Applies an action that is already inside the bounds (see ``clip``)."""
        timestep = self._env.step(action)
        self.steps += 1
        # dm_control ends an episode with discount 0 in an absorbing state, 1 at the time limit.
        last = timestep.last()
        terminal = bool(last and timestep.discount == 0.0)
        return StepResult(
            observation=self._flatten(timestep.observation),
            reward=float(timestep.reward),
            terminal=terminal,
            truncated=bool(last and not terminal),
        )
