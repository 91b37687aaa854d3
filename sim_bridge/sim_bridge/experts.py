"""Expert controllers for recording demonstrations.

A controller maps (observation, physics) to an action inside the bounds. The classical ones read
the simulator state directly (an expert may be privileged: only its states are recorded, never its
actions); a trained policy reads only the observation.

- ``pd`` (point_mass-easy): PD control of the mass to the target at the origin.
- ``lqr`` (cartpole-balance, cartpole-balance_sparse): infinite-horizon discrete LQR on the model
  linearised (central differences of MuJoCo steps) about the upright pole, the action held over
  the control step.
- ``swingup`` (cartpole-swingup, cartpole-swingup_sparse): energy pumping of the pole through the
  cart, with a weak centring term, handing over to the ``lqr`` gain near the top.
- ``energy`` (pendulum-swingup): energy pumping towards the upright energy (Astrom & Furuta),
  switching to PD near the top.
- ``ik`` (reacher-easy): the two-link arm's inverse kinematics to the target, then joint-space PD
  to the nearer of the two solutions within the wrist's limits.
- ``checkpoint:<dir>`` (any task): the deterministic policy of a learner checkpoint
  (``<run_dir>/checkpoint``), see ``checkpoint_policy``.
- ``module:function`` (any task): a trained policy from elsewhere: ``function(spec: TaskSpec)``
  returns a callable mapping a flat observation (the EnvSpec order) to an action.

The recorder clips every action to the bounds.
"""

import importlib
from collections.abc import Callable

import mujoco
import numpy as np
import scipy.linalg

from .checkpoint_policy import checkpoint_controller
from .envs import Env, TaskSpec

Controller = Callable[[np.ndarray, object], np.ndarray]

DEFAULT_CONTROLLERS = {
    "point_mass-easy": "pd",
    "cartpole-balance": "lqr",
    "cartpole-balance_sparse": "lqr",
    "cartpole-swingup": "swingup",
    "cartpole-swingup_sparse": "swingup",
    "pendulum-swingup": "energy",
    "reacher-easy": "ik",
}


class UnknownControllerError(ValueError):
    pass


def pd_point_mass(env: Env, kp: float = 30.0, kd: float = 8.0) -> Controller:
    half = env.spec.observation_size // 2

    def act(observation: np.ndarray, physics) -> np.ndarray:
        position, velocity = observation[:half], observation[half:]
        return -kp * position - kd * velocity

    return act


def _linearise(model, n_sub_steps: int, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Discrete (A, B) of one control step about qpos = qvel = ctrl = 0, by central differences.

    Done by hand because mjd_transitionFD does not support the RK4 integrator cartpole uses.
    """
    data = mujoco.MjData(model)
    nq, nv, nu = model.nq, model.nv, model.nu

    def step(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        mujoco.mj_resetData(model, data)
        data.qpos[:], data.qvel[:], data.ctrl[:] = x[:nq], x[nq:], u
        for _ in range(n_sub_steps):
            mujoco.mj_step(model, data)
        return np.concatenate([data.qpos, data.qvel])

    x0, u0 = np.zeros(nq + nv), np.zeros(nu)
    a = np.column_stack([(step(x0 + d, u0) - step(x0 - d, u0)) / (2 * eps) for d in eps * np.eye(nq + nv)])
    b = np.column_stack([(step(x0, u0 + d) - step(x0, u0 - d)) / (2 * eps) for d in eps * np.eye(nu)])
    return a, b


def _cartpole_lqr_gain(env: Env) -> tuple[np.ndarray, np.ndarray]:
    """LQR gain about qpos = 0 (cart centred, pole upright), and the linearised B."""
    model = env.physics.model.ptr
    a, b = _linearise(model, round(env.spec.control_timestep / model.opt.timestep))
    q = np.diag([1.0, 20.0, 0.5, 1.0])
    r = np.eye(b.shape[1]) * 0.5
    p = scipy.linalg.solve_discrete_are(a, b, q, r)
    return np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a), b


def _wrap(angle):
    """An angle in (-pi, pi]."""
    return np.arctan2(np.sin(angle), np.cos(angle))


def _cartpole_state(physics) -> np.ndarray:
    x = np.concatenate([physics.data.qpos, physics.data.qvel])
    x[1] = _wrap(x[1])  # pole angle from upright, in (-pi, pi]
    return x


def lqr_cartpole(env: Env) -> Controller:
    gain, _ = _cartpole_lqr_gain(env)

    def act(observation: np.ndarray, physics) -> np.ndarray:
        return -gain @ _cartpole_state(physics)

    return act


def _hinge_energy_terms(model, joint: int) -> tuple[Callable[[float], float], float, float]:
    """Potential energy as a function of the hinge angle, the upright angle, and the inertia."""
    scratch = mujoco.MjData(model)

    def potential(angle: float) -> float:
        scratch.qpos[:] = 0.0
        scratch.qpos[joint] = angle
        mujoco.mj_kinematics(model, scratch)
        mujoco.mj_comPos(model, scratch)
        mujoco.mj_energyPos(model, scratch)
        return float(scratch.energy[0])

    # Potential is extreme at 0 and pi; the upright angle is the maximum.
    up = 0.0 if potential(0.0) > potential(np.pi) else np.pi
    # Inertia about the hinge from the kinetic energy at unit angular velocity.
    scratch.qpos[:], scratch.qvel[:] = 0.0, 0.0
    scratch.qpos[joint], scratch.qvel[joint] = up, 1.0
    mujoco.mj_forward(model, scratch)
    mujoco.mj_energyVel(model, scratch)
    return potential, up, 2.0 * float(scratch.energy[1])


def swingup_cartpole(
    env: Env, pump_gain: float = 10.0, centre_kp: float = 1.0, centre_kd: float = 1.0
) -> Controller:
    gain, b = _cartpole_lqr_gain(env)
    potential, _, inertia = _hinge_energy_terms(env.physics.model.ptr, 1)
    e_up = potential(0.0)
    # How a push of the cart turns the pole (at the top); at angle q it scales with cos(q).
    push_sign = np.sign(b[3, 0])

    def act(observation: np.ndarray, physics) -> np.ndarray:
        x = _cartpole_state(physics)
        position, angle, velocity, spin = x
        if np.cos(angle) > np.cos(0.4):
            return -gain @ x
        energy = 0.5 * inertia * spin**2 + potential(angle)
        pump = pump_gain * (e_up - energy) * push_sign * spin * np.cos(angle)
        return np.array([pump - centre_kp * position - centre_kd * velocity])

    return act


def energy_pendulum(env: Env, pump_gain: float = 4.0, kp: float = 6.0, kd: float = 1.5) -> Controller:
    potential, up, inertia = _hinge_energy_terms(env.physics.model.ptr, 0)
    e_up = potential(up)

    def act(observation: np.ndarray, physics) -> np.ndarray:
        angle = float(physics.data.qpos[0])
        velocity = float(physics.data.qvel[0])
        error = _wrap(angle - up)
        if abs(error) < 0.5:
            return np.array([-kp * error - kd * velocity])
        energy = 0.5 * inertia * velocity**2 + potential(angle)
        # Push along the velocity while below the upright energy, against it above.
        direction = np.sign(velocity) if velocity != 0.0 else 1.0
        return np.array([pump_gain * (e_up - energy) * direction])

    return act


def ik_reacher(env: Env, kp: float = 5.0, kd: float = 0.5) -> Controller:
    model = env.physics.model.ptr
    finger, target = model.geom("finger").id, model.geom("target").id
    # The arm's geometry, read from the model at qpos = 0: shoulder and wrist anchors, finger.
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    shoulder, wrist = data.xanchor[0, :2].copy(), data.xanchor[1, :2].copy()
    upper, lower = wrist - shoulder, data.geom_xpos[finger, :2] - wrist
    upper_length, lower_length = np.linalg.norm(upper), np.linalg.norm(lower)
    upper_angle = np.arctan2(upper[1], upper[0])
    lower_offset = np.arctan2(lower[1], lower[0]) - upper_angle
    wrist_limit = model.jnt_range[1, 1]

    def joint_goals(goal: np.ndarray):
        """Both (shoulder, wrist) solutions that put the finger on `goal` (law of cosines)."""
        to_goal = goal - shoulder
        lengths = upper_length**2 + lower_length**2
        cos_wrist = (to_goal @ to_goal - lengths) / (2 * upper_length * lower_length)
        bend = np.arccos(np.clip(cos_wrist, -1.0, 1.0))
        for wrist_angle in (bend, -bend):
            reach_x = upper_length + lower_length * np.cos(wrist_angle)
            reach_y = lower_length * np.sin(wrist_angle)
            shoulder_angle = np.arctan2(to_goal[1], to_goal[0]) - np.arctan2(reach_y, reach_x) - upper_angle
            yield _wrap(shoulder_angle), _wrap(wrist_angle - lower_offset)

    def act(observation: np.ndarray, physics) -> np.ndarray:
        qpos, qvel = physics.data.qpos, physics.data.qvel
        # The shoulder turns freely (its error wraps); the wrist is limited and may not wrap.
        errors = [
            np.array([_wrap(shoulder_goal - qpos[0]), wrist_goal - qpos[1]])
            for shoulder_goal, wrist_goal in joint_goals(physics.data.geom_xpos[target, :2])
            if abs(wrist_goal) <= wrist_limit
        ]
        error = min(errors, key=lambda e: np.abs(e).sum())
        return kp * error - kd * qvel

    return act


CHECKPOINT_PREFIX = "checkpoint:"


def policy_from_module(spec: TaskSpec, target: str) -> Controller:
    if target.startswith(CHECKPOINT_PREFIX):
        policy = checkpoint_controller(spec, target.removeprefix(CHECKPOINT_PREFIX))
    else:
        module_name, _, function_name = target.partition(":")
        try:
            factory = getattr(importlib.import_module(module_name), function_name)
        except (ImportError, AttributeError) as error:
            raise UnknownControllerError(f"cannot load policy factory {target!r}: {error}") from error
        policy = factory(spec)

    def act(observation: np.ndarray, physics) -> np.ndarray:
        return np.asarray(policy(observation), dtype=np.float64)

    return act


# Each classical controller and the tasks it knows: a sparse task is its dense twin's physics
# with another reward, so the same controller serves both.
_CLASSICAL = {
    "pd": (("point_mass-easy",), pd_point_mass),
    "lqr": (("cartpole-balance", "cartpole-balance_sparse"), lqr_cartpole),
    "swingup": (("cartpole-swingup", "cartpole-swingup_sparse"), swingup_cartpole),
    "energy": (("pendulum-swingup",), energy_pendulum),
    "ik": (("reacher-easy",), ik_reacher),
}


def make_controller(name: str, env: Env) -> Controller:
    """A classical controller by name (for its tasks), or ``checkpoint:<dir>`` or
    ``module:function`` for a trained policy."""
    if ":" in name:
        return policy_from_module(env.spec, name)
    if name not in _CLASSICAL:
        raise UnknownControllerError(
            f"unknown controller {name!r}: "
            f"choose {', '.join(_CLASSICAL)}, checkpoint:<dir> or module:function"
        )
    tasks, factory = _CLASSICAL[name]
    if env.spec.task not in tasks:
        raise UnknownControllerError(f"controller {name!r} is for {' and '.join(tasks)}, not {env.spec.task}")
    return factory(env)


def rollout(
    env: Env, controller: Controller, should_stop: Callable[[], bool] = lambda: False
) -> tuple[list[np.ndarray] | None, float, bool]:
    """One episode: its states (reset one first), its return, and whether it ended terminal.

    States are None when ``should_stop`` said so before the episode ended.
    """
    states = [env.reset()]
    total = 0.0
    while not should_stop():
        action = env.clip(controller(states[-1], env.physics))
        result = env.step(action)
        states.append(result.observation)
        total += result.reward
        if result.terminal or result.truncated:
            return states, total, result.terminal
    return None, total, False
