"""How close each actor's mean action at D^e's states is to the expert's own action there.

The shipped bags hold no actions, but two of the experts can be asked again at any recorded
state (sim_bridge/sim_bridge/experts.py):
- point_mass-easy, ``pd``: clip(-30 p - 8 v, -1, 1) on the observation [p, v];
- reacher-easy, ``ik``: it reads the simulator, whose joint angles and velocities are the
  observation's ``position`` and ``velocity`` and whose target is the finger plus its
  ``to_target``; each state is put back into MuJoCo and the expert asked (clipped to the bounds,
  as the recorder did). Checked: on a fresh expert episode it returns the recorded actions
  exactly.
Compared where the expert acts (some |a| > 0.1; at rest on the target it does not). From the
repository root:

    .venv/bin/python docs/experiments/scale-free/label_check.py TASK RUN/learner/checkpoint [...]
"""

import json
import sys
from pathlib import Path

import mujoco
import numpy as np
from reward_check import load, mlp

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "sim_bridge"))
from sim_bridge.envs import Env
from sim_bridge.experts import ik_reacher


def point_mass_actions(states: np.ndarray) -> np.ndarray:
    return np.clip(-30 * states[:, :2] - 8 * states[:, 2:], -1, 1)


def reacher_actions(states: np.ndarray) -> np.ndarray:
    env = Env("reacher-easy", 0)
    env.reset()
    physics = env.physics
    model, data = physics.model.ptr, physics.data.ptr
    finger, target = model.geom("finger").id, model.geom("target").id
    names = env.spec.observation_names
    position = [names.index("position[0]"), names.index("position[1]")]
    to_target = [names.index("to_target[0]"), names.index("to_target[1]")]
    velocity = [names.index("velocity[0]"), names.index("velocity[1]")]
    act = ik_reacher(env)
    actions = []
    for state in states:
        data.qpos[:] = state[position]
        data.qvel[:] = state[velocity]
        mujoco.mj_kinematics(model, data)
        model.geom_pos[target, :2] = data.geom_xpos[finger, :2] + state[to_target]
        mujoco.mj_kinematics(model, data)
        actions.append(np.clip(act(state, physics), -1.0, 1.0))
    return np.array(actions)


EXPERTS = {"point_mass-easy": point_mass_actions, "reacher-easy": reacher_actions}


def main() -> None:
    task, checkpoints = sys.argv[1], sys.argv[2:]
    for checkpoint in checkpoints:
        weights = load(f"{checkpoint}/weights.safetensors")
        state = json.loads(Path(f"{checkpoint}/state.json").read_text())
        states = weights["expert.states"][np.array(state["expert_pairs"])]
        expert = EXPERTS[task](states)
        acting = np.abs(expert).max(1) > 0.1
        saturated = (np.abs(expert).max(1) >= 1).mean()
        parts = [
            f"expert acting at {acting.mean():.2f} of the states, saturated at {saturated:.2f}"
        ]
        for name in ("actor", "partner_actor"):
            if f"{name}.w1" not in weights:
                continue
            actions = np.tanh(mlp(weights, name, states[acting])[:, : expert.shape[1]])
            target = expert[acting]
            cosine = (actions * target).sum(1) / (
                np.linalg.norm(actions, axis=1) * np.linalg.norm(target, axis=1) + 1e-9
            )
            parts.append(
                f"{name}: mean |a - a_expert| {np.abs(actions - target).mean():.3f}, "
                f"median cosine {np.median(cosine):.3f}, opposed {(cosine < 0).mean():.2f}"
            )
        print(f"{checkpoint}: " + "; ".join(parts))


if __name__ == "__main__":
    main()
