"""A trained SAC-EO policy from a learner checkpoint, acting deterministically, in numpy.

The learner (Rust crate ``sac_eo``) writes ``<run_dir>/checkpoint/`` with ``state.json``
(dimensions and hyperparameters) and ``weights.safetensors`` (every network). The actor is
``obs -> Linear -> LayerNorm -> tanh -> Linear -> ReLU -> Linear -> [mean, raw log-std]``, its
weights stored ``[fan_in, fan_out]`` as ``actor.w1, b1, ln_gain, ln_bias, w2, b2, w3, b3``. Its
input is the raw observation (as f32; the learner normalizes only the forward models' inputs),
the deterministic action is ``tanh(mean)`` in [-1, 1], and the learner scales it linearly to the
env's bounds. This module does the same, so ``--controller checkpoint:<run_dir>/checkpoint``
records what the learner's evaluation episodes do.

The safetensors format is read directly (8-byte little-endian header length, a JSON header of
``{name: {dtype, shape, data_offsets}}``, then the raw tensor bytes): no dependency for it.
"""

import json
import struct
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .envs import TaskSpec

WEIGHTS = "weights.safetensors"
STATE = "state.json"
ACTOR_TENSORS = ("w1", "b1", "ln_gain", "ln_bias", "w2", "b2", "w3", "b3")
# The engine's LayerNorm epsilon (nodes/nn_engine/src/nn.rs LAYER_NORM_EPS).
LAYER_NORM_EPS = 1e-5
_DTYPES = {"F32": "<f4", "F64": "<f8", "F16": "<f2"}


class CheckpointError(ValueError):
    """A checkpoint that cannot be read or does not fit the task, naming the file and why."""


def read_safetensors(path: Path) -> dict[str, np.ndarray]:
    """Every tensor of a safetensors file (float dtypes only), as read-only numpy arrays."""
    try:
        data = path.read_bytes()
    except OSError as error:
        raise CheckpointError(f"{path}: cannot read: {error}") from error
    if len(data) < 8:
        raise CheckpointError(f"{path}: {len(data)} bytes, too short for a safetensors header")
    (header_len,) = struct.unpack("<Q", data[:8])
    if 8 + header_len > len(data):
        raise CheckpointError(f"{path}: header length {header_len} runs past the file ({len(data)} bytes)")
    try:
        header = json.loads(data[8 : 8 + header_len])
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise CheckpointError(f"{path}: header is not JSON: {error}") from error
    if not isinstance(header, dict):
        raise CheckpointError(f"{path}: header is not a JSON object")
    body = memoryview(data)[8 + header_len :]
    tensors = {}
    for name, entry in header.items():
        if name == "__metadata__":
            continue
        try:
            dtype, shape, (begin, end) = (
                entry["dtype"],
                [int(n) for n in entry["shape"]],
                entry["data_offsets"],
            )
        except (KeyError, TypeError, ValueError) as error:
            raise CheckpointError(f"{path}: tensor {name}: malformed header entry {entry!r}") from error
        if dtype not in _DTYPES:
            raise CheckpointError(
                f"{path}: tensor {name}: dtype {dtype} (expected one of {', '.join(_DTYPES)})"
            )
        expected = int(np.prod(shape, dtype=np.int64)) * np.dtype(_DTYPES[dtype]).itemsize
        if not (0 <= begin <= end <= len(body)) or end - begin != expected:
            raise CheckpointError(
                f"{path}: tensor {name}: data_offsets [{begin}, {end}] do not hold {shape} {dtype} "
                f"inside {len(body)} data bytes"
            )
        tensors[name] = np.frombuffer(body[begin:end], dtype=_DTYPES[dtype]).reshape(shape)
    return tensors


class CheckpointPolicy:
    """The deterministic actor of a checkpoint: ``policy(observation)`` is tanh(mean) in [-1, 1]."""

    def __init__(self, checkpoint_dir: Path | str):
        self.checkpoint_dir = Path(checkpoint_dir)
        state_path = self.checkpoint_dir / STATE
        try:
            state = json.loads(state_path.read_text())
            self.obs_dim, self.act_dim = int(state["obs_dim"]), int(state["act_dim"])
            hidden = int(state["config"]["hidden"])
        except OSError as error:
            raise CheckpointError(f"{state_path}: cannot read: {error}") from error
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
            raise CheckpointError(
                f"{state_path}: no obs_dim, act_dim and config.hidden: {error!r}"
            ) from error
        weights_path = self.checkpoint_dir / WEIGHTS
        tensors = read_safetensors(weights_path)
        expected_shapes = {
            "w1": (self.obs_dim, hidden),
            "b1": (hidden,),
            "ln_gain": (hidden,),
            "ln_bias": (hidden,),
            "w2": (hidden, hidden),
            "b2": (hidden,),
            "w3": (hidden, 2 * self.act_dim),
            "b3": (2 * self.act_dim,),
        }
        # float64 arithmetic: the engine's f32 rounding then differs from this by ~1e-6 at most.
        self._params = {}
        for name in ACTOR_TENSORS:
            full = f"actor.{name}"
            if full not in tensors:
                raise CheckpointError(f"{weights_path}: no tensor {full}")
            if tensors[full].shape != expected_shapes[name]:
                raise CheckpointError(
                    f"{weights_path}: tensor {full} has shape {list(tensors[full].shape)}, "
                    f"expected {list(expected_shapes[name])} (obs_dim {self.obs_dim}, act_dim "
                    f"{self.act_dim}, hidden {hidden} from {STATE})"
                )
            self._params[name] = tensors[full].astype(np.float64)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """Actions in [-1, 1] for one observation (``obs_dim``) or a batch (``rows x obs_dim``)."""
        p = self._params
        # The learner hands the actor f32 observations: round the same way first.
        x = np.asarray(observations, dtype=np.float32).astype(np.float64)
        if x.shape[-1:] != (self.obs_dim,):
            raise CheckpointError(
                f"{self.checkpoint_dir}: observation of shape {list(x.shape)}, the actor takes {self.obs_dim}"
            )
        z = x @ p["w1"] + p["b1"]
        z = z - z.mean(axis=-1, keepdims=True)
        z = z / np.sqrt((z * z).mean(axis=-1, keepdims=True) + LAYER_NORM_EPS)
        h1 = np.tanh(p["ln_gain"] * z + p["ln_bias"])
        h2 = np.maximum(h1 @ p["w2"] + p["b2"], 0.0)
        out = h2 @ p["w3"] + p["b3"]
        return np.tanh(out[..., : self.act_dim])


def scale_to_bounds(normalized: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """An action in the env's bounds from one in [-1, 1], as the learner's ``scaled_action``."""
    return low + (np.asarray(normalized, dtype=np.float64) + 1.0) * 0.5 * (high - low)


def checkpoint_controller(spec: TaskSpec, checkpoint_dir: Path | str) -> Callable[[np.ndarray], np.ndarray]:
    """The recorder's policy for ``checkpoint:<dir>``: observation -> action in the task's bounds."""
    policy = CheckpointPolicy(checkpoint_dir)
    if (policy.obs_dim, policy.act_dim) != (spec.observation_size, spec.action_size):
        raise CheckpointError(
            f"{policy.checkpoint_dir}: the checkpoint's actor maps {policy.obs_dim} observations to "
            f"{policy.act_dim} actions, {spec.task} has {spec.observation_size} and {spec.action_size}"
        )
    return lambda observation: scale_to_bounds(policy(observation), spec.action_low, spec.action_high)
