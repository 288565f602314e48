"""The native vector env against Gymnasium's SyncVectorEnv of the single env, bit for bit:
autoreset modes, infos (episode metrics, failures), per-column reset options, per-column
failures and Gymnasium's vector wrappers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.wrappers import vector as wrappers

import regen_suspension  # noqa: F401  (registers the environments)
from regen_suspension.designs import presets
from regen_suspension.envs import ENV_ID
from regen_suspension.envs.env import QuarterCarRSAEnv
from regen_suspension.envs.vector_env import QuarterCarRSAVectorEnv
from regen_suspension.models.quarter_car import EndStops, QuarterCar
from regen_suspension.simulation.simulator import FAILURE_STROKE

#: episodes of 100 steps that end at different steps: random classes and speeds, and
#: termination at end-stop hits; sensor noise checks that each env draws its own, once
MIXED = {
    "episode_duration_s": 1.0,
    "road_classes": ["B", "D", "E"],
    "speed_range_m_s": [10.0, 30.0],
    "termination": {"on_end_stop_hit": True},
    "observation": {"noise_std": {"body_accel_m_s2": 0.1}},
}
#: stops that cannot hold a rough road: on class E or H the RSA's stroke reaches its toggle
SOFT_STOPS = QuarterCar(
    end_stops=EndStops(stiffness_n_per_m=1e3, cubic_stiffness_n_per_m3=0.0,
                       solid_stiffness_n_per_m=0.0, damping_n_s_per_m=0.0)
)  # fmt: skip


@pytest.fixture
def soft_stops(monkeypatch):
    """The passenger car on stops too soft for rough roads: its cars really fail."""
    monkeypatch.setitem(presets.VEHICLES, "passenger", SOFT_STOPS)


def assert_same(a, b, where=""):
    """Equal infos (dicts of arrays, nested), observations or values, dtypes included."""
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{k}]")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (where, sorted(a), sorted(b))
        for key in a:
            assert_same(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, where
        if a.dtype == object:
            for x, y in zip(a, b, strict=True):
                assert_same(x, y, where)
        else:
            assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), where
    else:
        assert type(a) is type(b) and a == b, (where, a, b)


def assert_columns(batch, reference, columns):
    """The columns ``columns`` of a step's results (obs, reward, flags, infos) equal a
    reference batch's, bit for bit: every key of the reference's infos, masks included."""
    names = ("obs", "reward", "terminated", "truncated")
    for name, ours, theirs in zip(names, batch[:4], reference[:4], strict=True):
        assert np.array_equal(ours[columns], theirs), name
    infos, ref_infos = batch[4], reference[4]
    for key, value in ref_infos.items():
        if isinstance(value, dict):
            assert_columns((*batch[:4], infos[key]), (*reference[:4], value), columns)
        elif value.dtype == object:
            assert list(infos[key][columns]) == list(value), key
        else:
            assert np.array_equal(infos[key][columns], value, equal_nan=True), key


def sync_env(n, config, mode=AutoresetMode.NEXT_STEP):
    return SyncVectorEnv([lambda: QuarterCarRSAEnv(config) for _ in range(n)], autoreset_mode=mode)


def run_both(native, reference, actions, seed, options=None, nan_on_restart=False):
    """Step both through ``actions``; count the episodes that were terminated by a failure,
    terminated otherwise and truncated."""
    assert_same(
        native.reset(seed=seed, options=options), reference.reset(seed=seed, options=options)
    )
    restart = np.zeros(native.num_envs, bool)
    ends = {"failed": 0, "terminated": 0, "truncated": 0}
    for k, action in enumerate(actions):
        if nan_on_restart:  # NEXT_STEP ignores the action of a column it restarts
            action = action.copy()
            action[restart] = np.nan
        ours, theirs = native.step(action), reference.step(action)
        names = ("obs", "reward", "terminated", "truncated", "infos")
        for a, b, name in zip(ours, theirs, names, strict=True):
            assert_same(a, b, f"step {k} {name}")
        restart = ours[2] | ours[3]
        infos = ours[4].get("final_info", ours[4])
        failed = int(infos["_failure"].sum()) if "failure" in infos else 0
        ends["failed"] += failed
        ends["terminated"] += int(ours[2].sum()) - failed
        ends["truncated"] += int(ours[3].sum())
    return ends


#: cars that fail (soft stops on classes E and H) next to cars that do not
FAILING = {**MIXED, "road_classes": ["B", "E", "H"], "termination": {"on_end_stop_hit": False}}


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize(("config", "ending"), [(MIXED, "terminated"), (FAILING, "failed")])
def test_native_vector_env_is_sync_vector_env_bit_for_bit(mode, config, ending, soft_stops):
    """Observations, rewards, flags and infos (episode metrics, failures, reset infos, final
    obs and info) through many autoresets, with end-stop terminations or failing cars, and
    truncations, ending episodes at different steps in each column."""
    n, steps = 4, 260
    actions = np.random.default_rng(3).uniform(-1.2, 1.2, (steps, n, 1)).astype(np.float32)
    native = QuarterCarRSAVectorEnv(n, config, autoreset_mode=mode)
    ends = run_both(native, sync_env(n, config, mode), actions, seed=11,
                    nan_on_restart=mode == AutoresetMode.NEXT_STEP)  # fmt: skip
    assert ends[ending] >= 2 and ends["truncated"] >= 2, ends


def test_reset_options_are_passed_to_every_column_like_sync_vector_env():
    n, steps = 3, 120
    actions = np.random.default_rng(4).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    options = {"road_class": "D", "speed": 17.5, "road_seed": 5}
    config = {"episode_duration_s": 1.0}
    ends = run_both(QuarterCarRSAVectorEnv(n, config), sync_env(n, config), actions, 2, options)
    assert ends["truncated"] == n


def test_episode_metrics_are_in_the_infos_of_the_ending_step():
    n = 3
    venv = QuarterCarRSAVectorEnv(n, {"episode_duration_s": 1.0})
    venv.reset(seed=0)
    action = np.zeros((n, 1), np.float32)
    for _ in range(99):
        _, _, _, truncated, infos = venv.step(action)
        assert "episode_metrics" not in infos and not truncated.any()
    _, _, _, truncated, infos = venv.step(action)
    assert truncated.all() and infos["_episode_metrics"].all()
    metrics = infos["episode_metrics"]
    for i in range(n):  # still the finished episode's until the column restarts
        for key, value in venv.episode_metrics(i).items():
            assert metrics[key][i] == value and metrics[f"_{key}"][i]
    assert metrics["weighted_rms_accel"].min() > 0.1
    _, reward, _, truncated, infos = venv.step(action)  # the restart step
    assert not truncated.any() and np.all(reward == 0.0)
    assert "episode_metrics" not in infos and "reward_comfort" not in infos
    assert list(infos["road_class"]) == ["C"] * n and infos["_road_class"].all()


# -- per-column options ---------------------------------------------------------------------
def single_rollout(seed, options, actions, config):
    env = QuarterCarRSAEnv(config)
    obs, info = env.reset(seed=seed, options=options)
    out = [obs]
    for a in actions:
        out.append(env.step(a)[0])
    return np.array(out), env.task.sim.road[0], info


def test_per_column_reset_options_pin_each_column_to_its_road():
    n, steps = 4, 30
    config = {"episode_duration_s": 1.0, "road_classes": ["A", "B", "C"]}
    actions = np.random.default_rng(5).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    classes = ["A", "B", "C", "D"]
    forms = {
        "arrays per key": {"road_seed": np.arange(100, 104), "road_class": classes, "speed": 15.0},
        "a dict per column": [
            {"road_seed": 100 + i, "road_class": c, "speed": 15.0} for i, c in enumerate(classes)
        ],
    }
    for form, options in forms.items():
        venv = QuarterCarRSAVectorEnv(n, config)
        obs, infos = venv.reset(seed=50, options=options)
        trajectory = [obs] + [venv.step(a)[0] for a in actions]
        for i in range(n):
            # another env seed: the pinned road and speed do not depend on it
            expected, road, info = single_rollout(
                50 + i, {"road_seed": 100 + i, "road_class": classes[i], "speed": 15.0},
                actions[:, i], config,
            )  # fmt: skip
            assert np.array_equal(np.array(trajectory)[:, i], expected), (form, i)
            assert np.array_equal(venv.task.sim.road[i, : road.size], road)
            assert infos["road_class"][i] == classes[i] == info["road_class"]
        other_seed = QuarterCarRSAEnv(config)
        other_seed.reset(seed=999, options={"road_seed": 100, "road_class": "A", "speed": 15.0})
        assert np.array_equal(other_seed.task.sim.road[0], venv.task.sim.road[0, : road.size])
    mixed = QuarterCarRSAVectorEnv(n, config)
    mixed.reset(seed=50, options=[{"road_class": "D"}, None, {}, {"speed": 33.0}])
    assert mixed.task.road_class[0] == "D" and mixed.task.sim.speed[3] == 33.0


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ([{"road_class": "C"}] * 3, ValueError, r"3 dicts for 4 envs"),
        ({"road_seed": [1, 2, 3]}, ValueError, r"'road_seed': 3 values for 4 envs"),
        ({"speed": np.ones((4, 1))}, ValueError, r"'speed': an array of shape \(4, 1\)"),
        ([{}, {}, "C", {}], TypeError, r"options\[2\] must be a dict"),
        ("C", TypeError, r"a sequence of num_envs dicts"),
        ([{}, {}, {"road": "C"}, {}], ValueError, r"unknown reset options \['road'\]"),
        ({"speed": [20.0, 20.0, -1.0, 20.0]}, ValueError, r"reset option speed=-1.0 m/s"),
        (
            {"road_class": ["C", "C", "C", "Z"]},
            ValueError,
            r"road_class: (?s:.*)valid classes are A",
        ),
    ],
)
def test_invalid_reset_options_are_clear_errors_and_change_nothing(options, error, match):
    n = 4
    venv = QuarterCarRSAVectorEnv(n, {"episode_duration_s": 1.0})
    twin = QuarterCarRSAVectorEnv(n, {"episode_duration_s": 1.0})
    action = np.full((n, 1), 0.3, np.float32)
    for env in (venv, twin):
        env.reset(seed=1)
        env.step(action)
    with pytest.raises(error, match=match):
        venv.reset(options=options)
    for _ in range(3):  # the failed reset left every column as it was
        assert_same(venv.step(action), twin.step(action))


# -- per-column failures --------------------------------------------------------------------
def test_a_car_leaving_its_stroke_ends_its_own_episode_only(soft_stops):
    """Column 0 on class H fails (a real stroke failure of the simulator); the columns on
    class A go on bit for bit as in a batch without it, and column 0 restarts."""
    config = {"episode_duration_s": 1.0}
    steps = 150
    actions = np.random.default_rng(6).uniform(-1, 1, (steps, 3, 1)).astype(np.float32)
    with_failure = QuarterCarRSAVectorEnv(3, config)
    without = QuarterCarRSAVectorEnv(2, config)
    with_failure.reset(seed=[7, 8, 9], options={"road_class": ["H", "A", "A"]})
    without.reset(seed=[8, 9], options={"road_class": ["A", "A"]})
    failures = []
    for k in range(steps):
        obs, reward, terminated, truncated, infos = with_failure.step(actions[k])
        ref = without.step(actions[k, 1:])
        assert_columns((obs, reward, terminated, truncated, infos), ref, [1, 2])
        if terminated[0]:
            assert not truncated[0] and infos["_failure"].tolist() == [True, False, False]
            failures.append((k, infos["failure"][0], infos["episode_time_s"][0]))
            assert infos["_episode_metrics"][0]
            assert np.isfinite(obs[0]).all() and np.isfinite(reward[0])
    assert failures and failures[0][0] < 40  # within 0.4 s (the road blends in over 0.1 s)
    k, reason, time_s = failures[0]
    assert "stroke reached its mechanism's end" in reason
    assert f"t = {time_s:.6g} s after its start" in reason
    assert 0.0 < time_s <= (k + 1) * 0.01


def test_an_injected_failure_ends_that_column_and_no_other():
    """The env layer reads the simulator's status (the physics of failing and freezing is
    tested in test_failures.py): marking a car failed, as the kernel does, must terminate that
    column alone with the simulator's reason and episode time, then restart it."""
    config = {"episode_duration_s": 1.0}
    n, steps, fail_at = 4, 150, 30
    actions = np.random.default_rng(8).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    venv = QuarterCarRSAVectorEnv(n, config)
    venv.reset(seed=[1, 2, 3, 4])
    reference = QuarterCarRSAVectorEnv(n - 1, config)
    reference.reset(seed=[1, 3, 4])
    keep = [0, 2, 3]
    for k in range(steps):
        if k == fail_at:
            venv.task.sim.status[1] = FAILURE_STROKE
        obs, reward, terminated, truncated, infos = venv.step(actions[k])
        ref = reference.step(actions[k, keep])
        assert_columns((obs, reward, terminated, truncated, infos), ref, keep)
        if k == fail_at:
            assert terminated.tolist() == [False, True, False, False] and not truncated.any()
            assert infos["_failure"].tolist() == [False, True, False, False]
            assert venv.task.sim.failure_reason(1) == f"car 1: {infos['failure'][1]}"
            assert infos["episode_time_s"][1] == pytest.approx(fail_at * 0.01, abs=1e-12)
            assert "t = 0.3 s after its start" in infos["failure"][1]
            assert infos["_episode_metrics"].tolist() == [False, True, False, False]
        elif k == fail_at + 1:  # the restart
            assert reward[1] == 0.0 and infos["_road_class"].tolist() == [False, True, False, False]
            assert not infos["_reward_comfort"][1] and infos["_reward_comfort"][keep].all()
        else:
            assert not terminated[1] and "failure" not in infos
    # restarted at fail_at + 1, truncated 100 steps later, restarted, then 17 steps
    assert venv.task.steps[1] == 17


def test_the_single_env_terminates_a_failed_car_with_its_reason(soft_stops):
    env = QuarterCarRSAEnv({"episode_duration_s": 1.0, "road_classes": ["H"]})
    env.reset(seed=0)
    for k in range(100):
        obs, reward, terminated, truncated, info = env.step(np.array([-1.0], np.float32))
        assert info["episode_time_s"] <= (k + 1) * 0.01 + 1e-12
        if terminated:
            break
    assert terminated and not truncated and k < 99
    assert env.task.sim.failure_reason(0) == f"car 0: {info['failure']}"
    assert f"t = {info['episode_time_s']:.6g} s after its start" in info["failure"]
    assert info["episode_metrics"] == env.episode_metrics()
    assert np.isfinite(obs).all() and np.isfinite(reward)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.array([0.0], np.float32))
    env.reset(options={"road_class": "A"})
    _, _, terminated, _, info = env.step(np.array([0.0], np.float32))
    assert not terminated and "failure" not in info
    assert info["episode_time_s"] == pytest.approx(0.01, abs=1e-15)


# -- the autoreset modes and Gymnasium's vector wrappers --------------------------------------
def test_autoreset_mode_is_an_argument_of_make_vec():
    venv = gym.make_vec(
        ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
    )  # fmt: skip
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert QuarterCarRSAVectorEnv(2).metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert QuarterCarRSAVectorEnv(2, autoreset_mode="SameStep").autoreset_mode.name == "SAME_STEP"
    with pytest.raises(ValueError, match=r"autoreset_mode must be AutoresetMode\.NEXT_STEP"):
        QuarterCarRSAVectorEnv(2, autoreset_mode=AutoresetMode.DISABLED)
    with pytest.raises(ValueError, match="NEXT_STEP"):  # why NEXT_STEP is the default
        wrappers.NormalizeObservation(QuarterCarRSAVectorEnv(2, autoreset_mode="SameStep"))


WRAPPERS = {
    "NormalizeObservation": wrappers.NormalizeObservation,
    "TransformObservation": lambda env: wrappers.TransformObservation(
        env, lambda obs: 2.0 * obs - 1.0, env.observation_space
    ),
    "FlattenObservation": wrappers.FlattenObservation,
    "RecordEpisodeStatistics": wrappers.RecordEpisodeStatistics,
    "NormalizeReward": wrappers.NormalizeReward,
}


@pytest.mark.parametrize("name", list(WRAPPERS))
def test_gymnasium_vector_wrappers_work_through_autoresets(name):
    """Each wrapper wraps the native env and gives what it gives over SyncVectorEnv."""
    n, steps = 3, 130
    config = {**MIXED, "termination": {"on_end_stop_hit": False}, "road_classes": ["C"]}
    actions = np.random.default_rng(9).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    native = WRAPPERS[name](QuarterCarRSAVectorEnv(n, config))
    reference = WRAPPERS[name](sync_env(n, config))
    rewards = np.zeros(n)
    ours = native.reset(seed=3)
    assert_same(ours, reference.reset(seed=3))
    for k in range(steps):
        ours = native.step(actions[k])
        theirs = reference.step(actions[k])
        if name == "RecordEpisodeStatistics":  # wall-clock episode times differ
            for infos in (ours[4], theirs[4]):
                infos.get("episode", {}).pop("t", None)
        for a, b in zip(ours, theirs, strict=True):
            assert_same(a, b, f"step {k}")
        if k < 100:
            rewards += ours[1]
    assert ours[0].shape == (n, 7) and np.isfinite(ours[0]).all()
    if name == "RecordEpisodeStatistics":
        assert list(native.length_queue) == [100] * n
        assert np.array_equal(np.array(native.return_queue), rewards)
    if name == "NormalizeObservation":
        assert native.obs_rms.count > steps * n and np.abs(ours[0]).max() < 10
