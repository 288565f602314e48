"""A trained policy as one portable file (issue 11, ``regen-suspension export``): an ONNX model
(one opset, every weight inside, no external data) from the raw stacked sensor observation to
the load resistance, with the observation normalization, the actor, the action clipping and
the env's action and load maps inside, and its provenance in the model's metadata; and the same
weights as a numpy-only file for :class:`~regen_suspension.rl.numpy_policy.NumpyPolicy`.

The graph is written from the weights with ``onnx.helper`` (Gemm and activation layers, then
the maps as elementwise ops), not traced from torch: the file has exactly the inference path,
in float32, and no exporter version decides its content.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, PrivateAttr

from .. import __version__
from ..common.provenance import write_atomic
from .policy import PolicyController, PolicyError, TrainedPolicy, policy_digest

OPSET = 17
INPUT, OUTPUT, ACTION = "observation", "load_resistance_ohm", "action"


def policy_arrays(policy: TrainedPolicy) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The policy's inference weights (float32) and what they mean."""
    import torch

    sb3 = policy.model.policy
    linears = [m for m in sb3.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    activations = {type(m).__name__ for m in sb3.mlp_extractor.policy_net
                   if not isinstance(m, torch.nn.Linear)}  # fmt: skip
    if len(activations) > 1 or not activations <= {"Tanh", "ReLU"}:
        raise PolicyError(f"policy {policy.folder.name}: activations {sorted(activations)}; "
                          "the export writes Tanh or ReLU")  # fmt: skip
    arrays: dict[str, np.ndarray] = {}
    for k, layer in enumerate(linears):
        arrays[f"w{k}"] = layer.weight.detach().numpy().astype(np.float32)
        arrays[f"b{k}"] = layer.bias.detach().numpy().astype(np.float32)
    arrays["action_w"] = sb3.action_net.weight.detach().numpy().astype(np.float32)
    arrays["action_b"] = sb3.action_net.bias.detach().numpy().astype(np.float32)
    width = len(policy.channels) * policy.frame_stack
    norm = policy.normalization
    if norm is not None and norm.norm_obs:
        arrays["obs_mean"] = norm.obs_rms.mean.astype(np.float32)
        arrays["obs_scale"] = (1.0 / np.sqrt(norm.obs_rms.var + norm.epsilon)).astype(np.float32)
    task = _task(policy)
    config = policy.config
    metadata = {
        "format": "regen-suspension policy weights 1",
        "env_id": policy.env_id,
        "observation_channels": list(policy.channels),
        "frame_stack": policy.frame_stack,
        "observation_width": width,
        "observation_order": "frames oldest first, each the channels in order (float32, SI)",
        "normalize": "obs_mean" in arrays,
        "clip_obs": float(norm.clip_obs) if "obs_mean" in arrays else None,
        "n_layers": len(linears),
        "activation": next(iter(activations)) if activations else "Tanh",
        "action_map": {
            "scale": config.action.scale,
            "min_damping_n_s_per_m": float(task.damping_range[0]),
            "max_damping_n_s_per_m": float(task.damping_range[1]),
            "gain_n_s_ohm_per_m": float(task.load_map.gain_n_s_ohm_per_m()),
            "armature_resistance_ohm": float(task.load_map.armature_resistance_ohm),
        },
        "output": f"{OUTPUT}: the generator's load resistance (ohm, inf: open circuit); "
                  f"{ACTION}: the clipped mean action in [-1, 1]",
        "control_interval_s": config.simulation.control_interval_s,
        "package_version": __version__,
        "policy_digest": policy_digest(policy.folder),
        "source_run": policy.metadata.get("source_run"),
    }  # fmt: skip
    return arrays, metadata


def _task(policy: TrainedPolicy):
    from ..envs.task import QuarterCarTask

    return QuarterCarTask(policy.config, 1)


def write_npz(policy: TrainedPolicy, path: Path) -> Path:
    """The numpy runner's weights file (no pickle inside)."""
    arrays, metadata = policy_arrays(policy)
    buffer = io.BytesIO()
    np.savez(buffer, metadata_json=np.array(json.dumps(metadata)), **arrays)
    write_atomic(Path(path), buffer.getvalue())
    return Path(path)


def onnx_model(policy: TrainedPolicy):
    """The ONNX model (``onnx.ModelProto``, checked) of the policy's inference path."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    arrays, metadata = policy_arrays(policy)
    nodes, inits = [], []

    def const(name: str, value) -> str:
        inits.append(numpy_helper.from_array(np.asarray(value, dtype=np.float32), name))
        return name

    def op(kind: str, inputs: list[str], name: str, **attrs) -> str:
        nodes.append(helper.make_node(kind, inputs, [name], name=name, **attrs))
        return name

    x = INPUT
    if metadata["normalize"]:
        x = op("Sub", [x, const("obs_mean", arrays["obs_mean"])], "centered")
        x = op("Mul", [x, const("obs_scale", arrays["obs_scale"])], "scaled")
        clip = metadata["clip_obs"]
        x = op("Clip", [x, const("obs_lo", -clip), const("obs_hi", clip)], "normalized")
    for k in range(metadata["n_layers"]):
        x = op("Gemm", [x, const(f"w{k}", arrays[f"w{k}"]), const(f"b{k}", arrays[f"b{k}"])],
               f"linear{k}", transB=1)  # fmt: skip
        x = op("Tanh" if metadata["activation"] == "Tanh" else "Relu", [x], f"hidden{k}")
    x = op("Gemm", [x, const("action_w", arrays["action_w"]),
                    const("action_b", arrays["action_b"])], "mean_action", transB=1)  # fmt: skip
    action = op("Clip", [x, const("one_neg", -1.0), const("one", 1.0)], ACTION)
    amap = metadata["action_map"]
    lo, hi = amap["min_damping_n_s_per_m"], amap["max_damping_n_s_per_m"]
    half = op("Mul", [op("Add", [action, "one"], "a_plus_1"), const("one_half", 0.5)], "half")
    if amap["scale"] == "log":
        exponent = op("Mul", [half, const("log_ratio", np.log(np.float32(hi / lo)))], "exponent")
        damping = op("Mul", [const("c_lo", lo), op("Exp", [exponent], "ratio")], "damping")
    else:
        damping = op("Add", [const("c_lo", lo), op("Mul", [half, const("c_span", hi - lo)],
                                                   "span")], "damping")  # fmt: skip
    gain, r_a = amap["gain_n_s_ohm_per_m"], amap["armature_resistance_ohm"]
    raw = op("Sub", [op("Div", [const("gain", gain), damping], "k_over_c"),
                     const("r_a", r_a)], "raw_load")  # fmt: skip
    load = op("Max", [raw, const("zero", 0.0)], "nonnegative_load")
    shorted = op("GreaterOrEqual", [damping, const("short", gain / r_a)], "shorted")
    load = op("Where", [shorted, "zero", load], "load_or_short")
    open_ = op("LessOrEqual", [damping, "zero"], "open")
    op("Where", [open_, const("inf", np.inf), load], OUTPUT)

    width = metadata["observation_width"]
    graph = helper.make_graph(
        nodes, "regen_suspension_load_policy",
        [helper.make_tensor_value_info(INPUT, TensorProto.FLOAT, ["batch", width])],
        [helper.make_tensor_value_info(OUTPUT, TensorProto.FLOAT, ["batch", 1]),
         helper.make_tensor_value_info(ACTION, TensorProto.FLOAT, ["batch", 1])],
        inits,
    )  # fmt: skip
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name="regen-suspension",
                              producer_version=__version__)  # fmt: skip
    model.ir_version = 8  # readable by onnxruntime >= 1.14
    for key, value in metadata.items():
        text = value if isinstance(value, str) else json.dumps(value)
        model.metadata_props.append(onnx.StringStringEntryProto(key=key, value=text))
    onnx.checker.check_model(model, full_check=True)
    return model


def write_onnx(policy: TrainedPolicy, path: Path) -> Path:
    """One self-contained ONNX file (weights embedded), written atomically."""
    model = onnx_model(policy)
    write_atomic(Path(path), model.SerializeToString())
    return Path(path)


class ExportedController(PolicyController):
    """A policy's exported file (``runtime``: ``onnx`` through onnxruntime, ``numpy`` through
    :class:`NumpyPolicy`) in the closed loop, observing as :class:`PolicyController` does: the
    check that the exported file drives the plant as the trained policy does."""

    file: str = Field(min_length=1, description="the .onnx or .npz file")
    runtime: Literal["onnx", "numpy"] = "onnx"
    _runner: Any = PrivateAttr(None)

    def _act(self, stacked: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._runner is None:
            self._runner = _runner(self.file, self.runtime)
        load, action = self._runner(stacked)
        return (np.asarray(action, np.float64).reshape(-1),
                np.asarray(load, np.float64).reshape(-1))  # fmt: skip


def _runner(file: str, runtime: str):
    if runtime == "numpy":
        from .numpy_policy import NumpyPolicy

        policy = NumpyPolicy.load(file)
        return lambda x: (policy(x), policy.action(x))
    import onnxruntime

    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = 1  # one small MLP per call: threads only add latency
    session = onnxruntime.InferenceSession(file, options, providers=["CPUExecutionProvider"])
    return lambda x: tuple(session.run([OUTPUT, ACTION], {INPUT: x.astype(np.float32)}))
