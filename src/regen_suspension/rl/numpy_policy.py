"""A trained load policy with numpy only (issue 11): for targets without torch or onnxruntime.

``NumpyPolicy.load(path)`` reads the weights file ``regen-suspension export --npz`` writes (a
plain ``.npz``, read with ``allow_pickle=False``: no code runs) and maps a raw stacked
observation (float32, ``[n, frame_stack * channels]``, the oldest frame first, as the env gives
them) to the load resistance (ohm) through the same steps as the trained controller: the
observation normalized with the training statistics and clipped, the actor MLP, the mean
action clipped to [-1, 1], the env's action map to a damping and the RSA's load map to the
load. This module imports nothing but numpy and the standard library, so it can be copied
alone onto a target.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

ACTIVATIONS = {"Tanh": np.tanh, "ReLU": lambda x: np.maximum(x, 0.0)}


class NumpyPolicy:
    """The policy's forward pass and action map in numpy (float32 like the ONNX file)."""

    def __init__(self, arrays: dict[str, np.ndarray], metadata: dict) -> None:
        self.metadata = metadata
        self.layers = [(arrays[f"w{k}"], arrays[f"b{k}"]) for k in range(metadata["n_layers"])]
        self.action_w, self.action_b = arrays["action_w"], arrays["action_b"]
        self.normalize = bool(metadata["normalize"])
        if self.normalize:
            self.mean, self.scale = arrays["obs_mean"], arrays["obs_scale"]
            self.clip_obs = np.float32(metadata["clip_obs"])
        self.activation = ACTIVATIONS[metadata["activation"]]
        amap = metadata["action_map"]
        self.log_scale = amap["scale"] == "log"
        self.c_lo = np.float32(amap["min_damping_n_s_per_m"])
        self.c_hi = np.float32(amap["max_damping_n_s_per_m"])
        self.gain = np.float32(amap["gain_n_s_ohm_per_m"])
        self.r_a = np.float32(amap["armature_resistance_ohm"])
        self.width = int(metadata["observation_width"])

    @classmethod
    def load(cls, path: str | Path) -> NumpyPolicy:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
        metadata = json.loads(str(arrays.pop("metadata_json")))
        return cls(arrays, metadata)

    def action(self, observation: np.ndarray) -> np.ndarray:
        """The clipped mean action ([n, 1]) of raw stacked observations."""
        x = np.asarray(observation, dtype=np.float32).reshape(-1, self.width)
        if self.normalize:
            x = np.clip((x - self.mean) * self.scale, -self.clip_obs, self.clip_obs)
        for w, b in self.layers:
            x = self.activation(x @ w.T + b)
        return np.clip(x @ self.action_w.T + self.action_b, -1.0, 1.0)

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """The load resistance (ohm, [n, 1]; inf: open circuit) of raw stacked observations."""
        return self.load_of(self.action(observation))

    def load_of(self, action: np.ndarray) -> np.ndarray:
        half = np.float32(0.5) * (action + np.float32(1.0))
        if self.log_scale:
            damping = self.c_lo * np.exp(np.log(self.c_hi / self.c_lo) * half)
        else:
            damping = self.c_lo + half * (self.c_hi - self.c_lo)
        short = self.gain / self.r_a
        with np.errstate(divide="ignore"):
            load = np.maximum(self.gain / damping - self.r_a, np.float32(0.0))
        load = np.where(damping >= short, np.float32(0.0), load)
        return np.where(damping <= 0.0, np.float32(np.inf), load).astype(np.float32)
