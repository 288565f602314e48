"""Issue 10: ``train`` in the zoo's layout, the exact resume, the hyperparameter file, trained
policies as controllers (the env's observation rebuilt bit for bit) and ``ppo:`` in evaluate."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from click.testing import CliRunner
from training_helpers import RUN_NAME as NAME
from training_helpers import TINY_PPO as TINY

import regen_suspension  # noqa: F401  (registers the envs)
from regen_suspension.cli import main
from regen_suspension.control.closed_loop import measurements
from regen_suspension.envs import ENV_ID, ENV_ID_V1
from regen_suspension.envs.spec import load_env_config
from regen_suspension.envs.task import QuarterCarTask
from regen_suspension.rl import checkpoints
from regen_suspension.rl.policy import PolicyController, PolicyError, TrainedPolicy, export_policy
from regen_suspension.rl.ppo_config import PpoHyperparameters, parse_expression
from regen_suspension.rl.training import RunPaths, train

#: 2 s episodes, evaluations every 2 rollouts and checkpoints every 4
ARGS = {"eval_freq": 256, "save_freq": 512, "eval_episodes": 2,
        "overrides": {"episode_duration_s": 2.0}}  # fmt: skip


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("hp") / "ppo.yaml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def uninterrupted(tiny, tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("runs") / "a"
    result = train(ARGS, run, tiny, progress=False)
    assert result.num_timesteps == 1536 and result.resumed_from is None
    return run


def _weights(path: Path) -> dict[str, torch.Tensor]:
    from stable_baselines3 import PPO

    return PPO.load(path, device="cpu").policy.state_dict()


def _same_run(a: Path, b: Path) -> None:
    from stable_baselines3 import PPO

    wa, wb = _weights(a / f"{NAME}.zip"), _weights(b / f"{NAME}.zip")
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    ma, mb = (PPO.load(p / f"{NAME}.zip", device="cpu") for p in (a, b))
    assert (ma.num_timesteps, ma._n_updates) == (mb.num_timesteps, mb._n_updates) == (1536, 24)
    na, nb = (pickle.loads((p / NAME / "vecnormalize.pkl").read_bytes()) for p in (a, b))
    for stat in ("mean", "var", "count"):
        assert np.array_equal(getattr(na.obs_rms, stat), getattr(nb.obs_rms, stat))
        assert np.array_equal(getattr(na.ret_rms, stat), getattr(nb.ret_rms, stat))
    ea, eb = np.load(a / "evaluations.npz"), np.load(b / "evaluations.npz")
    assert sorted(ea.files) == sorted(eb.files)
    for key in ea.files:
        assert np.array_equal(ea[key], eb[key]), key


def test_cli_train_writes_the_zoo_layout_and_its_policy_evaluates(tiny, tmp_path):
    """The smoke test: train, save, load, evaluate (a few seconds)."""
    run = tmp_path / "run"
    result = CliRunner().invoke(main, [
        "train", "--config", str(tiny), "--run-dir", str(run), "--no-progress", "--seed", "3",
        "--eval-freq", "256", "--save-freq", "512", "--eval-episodes", "2",
        "--override", "episode_duration_s=2.0",
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "1536 timesteps" in result.output
    for name in (f"{NAME}.zip", "best_model.zip", "best_model_vecnormalize.pkl",
                 "evaluations.npz", "rl_model_512_steps.zip",
                 "rl_model_vecnormalize_1536_steps.pkl", "rl_model_resume_1536_steps.pkl",
                 f"{NAME}/config.yml", f"{NAME}/args.yml", f"{NAME}/env_config.yml",
                 f"{NAME}/vecnormalize.pkl", f"{NAME}/run.json"):  # fmt: skip
        assert (run / name).is_file(), name
    assert not (run / "rl_model_resume_512_steps.pkl").exists()  # only the last two kept
    record = json.loads((run / NAME / "run.json").read_text())
    assert record["seed"] == 3 and record["train_env_seeds"] == [10_000 + 4096 * 3, 4]
    assert record["eval_road_seeds"] == [20_000, 20_001]
    assert {"stable-baselines3", "torch", "regen-suspension"} <= set(record["versions"])
    ev = np.load(run / "evaluations.npz")
    assert ev["timesteps"].tolist() == [256, 512, 768, 1024, 1280, 1536]
    assert ev["results"].shape == ev["weighted_rms_accel"].shape == (6, 2)
    assert (ev["ep_lengths"] == 200).all()

    policy = export_policy(run, tmp_path / "policy")
    size = sum(p.stat().st_size for p in policy.iterdir())
    assert size < 1_000_000
    from regen_suspension.studies.evaluate import EvaluateSpec, evaluate

    cell = evaluate(EvaluateSpec(controller=f"ppo:{policy}", seeds=(0, 1), duration_s=2.0,
                                 warmup_s=0.5))  # fmt: skip
    assert cell["controller"]["class"] == "PolicyController"
    assert len(cell["controller"]["digest"]) == 64
    a_w = cell["metrics"]["weighted_rms_accel"]["mean"]
    assert 0.1 < a_w < 5.0


def test_a_resume_after_a_stop_repeats_the_uninterrupted_run_bit_for_bit(
    tiny, uninterrupted, tmp_path
):
    run = tmp_path / "b"
    stopped = train(ARGS, run, tiny, progress=False, stop_after=700)
    assert stopped.num_timesteps == 768  # the first rollout boundary past 700
    assert RunPaths(run, ENV_ID_V1).latest_checkpoint() == 768
    assert not (run / f"{NAME}.zip").exists()
    resumed = train({}, run, resume=True, progress=False)
    assert (resumed.num_timesteps, resumed.resumed_from) == (1536, 768)
    _same_run(uninterrupted, run)


def test_the_resume_needs_the_saved_random_states(tiny, uninterrupted, tmp_path, monkeypatch):
    """Without the torch / numpy states the resumed run departs: the test above can fail."""
    run = tmp_path / "c"
    train(ARGS, run, tiny, progress=False, stop_after=700)
    monkeypatch.setattr(checkpoints, "_set_rng_states", lambda states: None)
    train({}, run, resume=True, progress=False)
    wa, wc = _weights(uninterrupted / f"{NAME}.zip"), _weights(run / f"{NAME}.zip")
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)


def test_a_resume_refuses_other_arguments_and_needs_a_checkpoint(tiny, uninterrupted, tmp_path):
    with pytest.raises(ValueError, match="its seed is 0, not 5"):
        train({"seed": 5}, uninterrupted, resume=True, progress=False)
    with pytest.raises(ValueError, match="drop --config"):
        train({}, uninterrupted, tiny, resume=True, progress=False)
    with pytest.raises(FileExistsError, match="not empty"):
        train(ARGS, uninterrupted, tiny, progress=False)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(FileNotFoundError, match="not a run folder"):
        train({}, empty, resume=True, progress=False)
    with pytest.raises(ValueError, match="scalar reward"):
        train({"env": "regen_suspension/mo-QuarterCarRSA-v1"}, tmp_path / "mo", tiny)


def test_a_policy_refuses_another_env_id_or_observation_layout(uninterrupted):
    policy = TrainedPolicy(uninterrupted)
    config = policy.config
    policy.check_env(ENV_ID_V1, config)
    with pytest.raises(PolicyError, match="trained on regen_suspension/QuarterCarRSA-v1, not"):
        policy.check_env(ENV_ID, config)
    other = load_env_config("quarter_car_rsa_v1",
                            {"observation": {"body_velocity_estimate_hz": None}})  # fmt: skip
    with pytest.raises(PolicyError, match="reads the observation"):
        policy.check_env(None, other)
    from regen_suspension.studies.evaluate import EvaluateSpec

    with pytest.raises(ValueError, match="trained with the RSA 'vehicle_v1'"):
        from regen_suspension.studies.evaluate import build_law

        build_law(EvaluateSpec(controller=f"ppo:{uninterrupted}", rsa_preset="vehicle"))
    with pytest.raises(ValueError, match="neither a shipped policy"):
        EvaluateSpec(controller="ppo:no-such-policy")


def test_the_policy_controller_sees_and_does_what_the_env_does(uninterrupted):
    """The env's observation, stacked and normalized as SB3's wrappers do, against the
    controller's from the closed loop's measurements on the same road: the same bits, and the
    same loads, over a whole episode."""
    controller = PolicyController(source=str(uninterrupted))
    policy = controller.policy
    config = policy.config
    env = gym.make(ENV_ID_V1, config=config).unwrapped
    obs, _ = env.reset(seed=1, options={"road_seed": 77})
    plant = QuarterCarTask(config, 1)  # the same simulator, reset on the same road
    plant.reset([0], [1], [{"road_seed": 77}])
    view, state = plant.sim.kernel_view(), controller.start(1)
    width = len(policy.channels)
    stacked = np.zeros((1, width * policy.frame_stack), np.float32)
    for _ in range(config.episode_steps - 1):
        stacked = np.roll(stacked, -width, axis=1)
        stacked[:, -width:] = obs
        action = policy.act(stacked)
        load = controller.command(measurements(view, config.simulation.control_interval_s,
                                               False), state)  # fmt: skip
        assert np.array_equal(state.stacked, stacked)
        obs, _, _, _, info = env.step(action.astype(np.float32))
        assert info["load_resistance_ohm"] == load[0]
        plant.sim.step(load)


def test_zoo_expressions_are_read_without_eval():
    kwargs = parse_expression("dict(net_arch=dict(pi=[8], vf=[8]), activation_fn=nn.ReLU)", "pk")
    assert kwargs == {"net_arch": {"pi": [8], "vf": [8]}, "activation_fn": "ReLU"}
    assert parse_expression("{'norm_obs': True, 'gamma': 0.98}", "normalize") == {
        "norm_obs": True, "gamma": 0.98}  # fmt: skip
    for bad in ("__import__('os').system('true')", "dict(net_arch=open('x'))", "[1, 2]",
                "dict(**x)", "nn.Module"):  # fmt: skip
        with pytest.raises(ValueError):
            parse_expression(bad, "policy_kwargs")
    hp = PpoHyperparameters.model_validate({"n_timesteps": 1e6, "normalize": "dict(gamma=0.9)",
                                            "learning_rate": "lin_1e-3"})  # fmt: skip
    assert hp.n_timesteps == 1_000_000 and hp.normalize_kwargs.gamma == 0.9
    assert hp.ppo_kwargs()["learning_rate"](0.5) == pytest.approx(5e-4)
    assert PpoHyperparameters(n_timesteps=10).normalize_kwargs.gamma == 0.99  # PPO's
    for bad, match in (({"n_timesteps": 10, "batch_size": 1000}, "must divide"),
                       ({"n_timesteps": 10, "learning_rate": "exp_1e-3"}, "lin_"),
                       ({"n_timesteps": 10, "n_envs": 4, "gae": 0.9}, "gae"),
                       ({"n_timesteps": 10, "policy_kwargs": "dict(net_arch=[0])"}, "1..4096"),
                       ({"n_timesteps": 10, "policy_kwargs": {"lstm": 1}}, "lstm")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            PpoHyperparameters.model_validate(bad)


def test_the_shipped_hyperparameters_load_for_both_ids():
    from regen_suspension.rl.ppo_config import load_hyperparameters

    v1 = load_hyperparameters(ENV_ID_V1)
    assert v1.n_envs * v1.n_steps % v1.batch_size == 0
    load_hyperparameters(ENV_ID)
    from regen_suspension.common.config import ConfigFileError

    with pytest.raises(ConfigFileError, match="no entry for env"):
        load_hyperparameters("regen_suspension/mo-QuarterCarRSA-v1")


def test_a_policy_drives_its_gymnasium_env_and_refuses_another(uninterrupted):
    policy = TrainedPolicy(uninterrupted)
    env = gym.make(ENV_ID_V1, config=policy.config)
    agent = policy.agent(env)
    obs, _ = env.reset(seed=0)
    action = agent.reset(obs)
    for _ in range(50):
        assert action.shape == (1,) and -1 <= action[0] <= 1
        obs, *_ = env.step(action)
        action = agent.act(obs)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        v0 = gym.make(ENV_ID)
    with pytest.raises(PolicyError, match="trained on"):
        policy.agent(v0)
