import os
import sys
from pathlib import Path

# Run from the repository root, `sim_bridge` would otherwise resolve to the folder that holds the
# package (a namespace package) instead of the package.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "disable")
