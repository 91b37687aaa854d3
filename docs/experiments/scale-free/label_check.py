"""point_mass-easy: how close each actor's mean action at D^e's states is to the PD expert's own.

The expert (sim_bridge/sim_bridge/experts.py, ``pd``) acts clip(-30 p - 8 v, -1, 1) on the
observation [p, v], so its action at every recorded state is known, though the bag holds none.
Compared on the states where the expert acts (some |a| > 0.1; at rest on the target it does not).

    python label_check.py RUN_DIR/learner/checkpoint [...]
"""

import json
import sys
from pathlib import Path

import numpy as np

from reward_check import load, mlp


def main() -> None:
    for checkpoint in sys.argv[1:]:
        weights = load(f"{checkpoint}/weights.safetensors")
        state = json.loads(Path(f"{checkpoint}/state.json").read_text())
        states = weights["expert.states"][np.array(state["expert_pairs"])]
        expert = np.clip(-30 * states[:, :2] - 8 * states[:, 2:], -1, 1)
        acting = np.abs(expert).max(1) > 0.1
        parts = [f"expert acting at {acting.mean():.2f} of the states"]
        for name in ("actor", "partner_actor"):
            if f"{name}.w1" not in weights:
                continue
            actions = np.tanh(mlp(weights, name, states[acting])[:, :2])
            target = expert[acting]
            cosine = (actions * target).sum(1) / (
                np.linalg.norm(actions, axis=1) * np.linalg.norm(target, axis=1) + 1e-9
            )
            parts.append(
                f"{name}: mean |a - a_expert| {np.abs(actions - target).mean():.3f}, "
                f"median cosine {np.median(cosine):.3f}"
            )
        print(f"{checkpoint}: " + "; ".join(parts))


if __name__ == "__main__":
    main()
