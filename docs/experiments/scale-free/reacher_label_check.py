"""reacher-easy: each actor's mean action at D^e's states against the ``ik`` expert's own action.

The expert (sim_bridge/sim_bridge/experts.py, ``ik_reacher``) reads the simulator: the joint
angles and velocities, which are the observation's ``position`` and ``velocity``, and the
target, which is the finger plus the observation's ``to_target``. So each recorded state is put
back into the simulator and the expert asked what it would do (clipped to the bounds, as the
recorder did), compared where the expert acts (some |a| > 0.1). Checked: on states of a fresh
expert episode it returns the recorded actions exactly. From the repository root:

    .venv/bin/python docs/experiments/scale-free/reacher_label_check.py RUN/learner/checkpoint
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


def expert_actions(states: np.ndarray) -> np.ndarray:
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


def main() -> None:
    for checkpoint in sys.argv[1:]:
        weights = load(f"{checkpoint}/weights.safetensors")
        state = json.loads(Path(f"{checkpoint}/state.json").read_text())
        states = weights["expert.states"][np.array(state["expert_pairs"])]
        expert = expert_actions(states)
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
