"""Issue 11: a policy as one ONNX file and as numpy-only weights. The SB3 policy, onnxruntime
and the numpy runner agree to 1e-5 on 10 000 recorded observations; the exported files drive
the closed loop to the trained policy's metrics; the file is self-contained and says what it
is."""

from __future__ import annotations

import json

import numpy as np
import onnx
import onnxruntime
import pytest
from click.testing import CliRunner
from stable_baselines3.common.vec_env import VecFrameStack

from regen_suspension import __version__
from regen_suspension.cli import main
from regen_suspension.control.closed_loop import rollout
from regen_suspension.designs.presets import VEHICLES, vehicle_rsa_v1
from regen_suspension.models.road import IsoRoad
from regen_suspension.rl.export import OPSET, ExportedController
from regen_suspension.rl.numpy_policy import NumpyPolicy
from regen_suspension.rl.policy import PolicyController, TrainedPolicy, policy_digest
from regen_suspension.rl.sb3_vec_env import QuarterCarSB3VecEnv

POLICY = "v1-energy0.0125"


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export")
    result = CliRunner().invoke(main, ["export", POLICY, "--onnx", str(out / "p.onnx"),
                                       "--npz", str(out / "p.npz")])  # fmt: skip
    assert result.exit_code == 0, result.output
    return out / "p.onnx", out / "p.npz"


@pytest.fixture(scope="module")
def recorded():
    """10 000 stacked raw observations of the policy driving 16 envs of its spec."""
    policy = TrainedPolicy(POLICY)
    env = VecFrameStack(QuarterCarSB3VecEnv(16, policy.config, seed=5), policy.frame_stack)
    obs, rows = env.reset(), []
    for _ in range(625):
        rows.append(obs.copy())
        obs, *_ = env.step(policy.act(obs).reshape(-1, 1).astype(np.float32))
    return policy, np.concatenate(rows)


def test_sb3_onnxruntime_and_numpy_agree_on_10000_observations(exported, recorded):
    policy, obs = recorded
    assert obs.shape == (10_000, len(policy.channels) * policy.frame_stack)
    action = policy.act(obs)
    load = PolicyController(source=POLICY)._action_map.load_resistance(action)
    assert action.min() < -0.2 and action.max() > 0.2  # the recording spans the action range
    session = onnxruntime.InferenceSession(str(exported[0]), providers=["CPUExecutionProvider"])
    onnx_load, onnx_action = session.run(None, {"observation": obs})
    runner = NumpyPolicy.load(exported[1])
    for got_action, got_load in ((onnx_action, onnx_load), (runner.action(obs), runner(obs))):
        np.testing.assert_allclose(got_action[:, 0], action, rtol=0, atol=1e-5)
        np.testing.assert_allclose(got_load[:, 0], load, rtol=1e-5)


def test_the_onnx_file_is_self_contained_with_its_metadata(exported):
    model = onnx.load(str(exported[0]))
    onnx.checker.check_model(model, full_check=True)
    assert [(o.domain, o.version) for o in model.opset_import] == [("", OPSET)]
    assert all(t.data_location != onnx.TensorProto.EXTERNAL for t in model.graph.initializer)
    assert not list(exported[0].parent.glob("*.data"))
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["env_id"] == "regen_suspension/QuarterCarRSA-v1"
    assert json.loads(meta["observation_channels"])[-1] == "body_velocity_estimate_m_s"
    assert json.loads(meta["frame_stack"]) == 4
    assert "ohm" in meta["output"] and meta["package_version"] == __version__
    assert meta["policy_digest"] == policy_digest(TrainedPolicy(POLICY).folder)
    assert meta["source_run"].endswith("ship_w0125_s0")
    assert [i.name for i in model.graph.input] == ["observation"]
    assert [o.name for o in model.graph.output] == ["load_resistance_ohm", "action"]


def test_the_exported_files_drive_the_closed_loop_as_the_policy_does(exported):
    roads = [IsoRoad(road_class="C").profile(20.0 * 16, np.random.default_rng(s)) for s in (0, 1)]
    window = (roads, 20.0, 10.0, 5.0)
    plant = (vehicle_rsa_v1(), VEHICLES["passenger_v1"])
    reference = rollout(*plant, PolicyController(source=POLICY), *window)
    for file, runtime in ((exported[0], "onnx"), (exported[1], "numpy")):
        metrics = rollout(*plant, ExportedController(source=POLICY, file=str(file),
                                                     runtime=runtime), *window)  # fmt: skip
        for name in ("weighted_rms_accel", "mean_harvested_power_w",
                     "rms_dynamic_tire_load_ratio", "max_suspension_travel"):  # fmt: skip
            np.testing.assert_allclose(metrics[name], reference[name], rtol=1e-6, err_msg=name)


def test_export_needs_an_output_and_a_policy(tmp_path):
    result = CliRunner().invoke(main, ["export", POLICY])
    assert result.exit_code != 0 and "--onnx" in result.output
    result = CliRunner().invoke(main, ["export", "no-such", "--npz", str(tmp_path / "x.npz")])
    assert result.exit_code != 0 and "neither a shipped policy" in result.output
