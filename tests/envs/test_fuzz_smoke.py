"""The env fuzzer (benchmarks/fuzz_env.py) on a short campaign: it counts exactly, resumes
from its checkpoint to the same result, replays a case bit for bit, and reports what it is
meant to catch (ledger violations, non-finite values, exceptions)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension import __version__
from regen_suspension.envs.env import QuarterCarRSAEnv
from regen_suspension.envs.vector_env import QuarterCarRSAVectorEnv

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "fuzz_env.py"
STEPS = 60_000
SEED = 1


def _load():
    spec = importlib.util.spec_from_file_location("fuzz_env", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["fuzz_env"] = module  # dataclass-free, but keep the usual import contract
    spec.loader.exec_module(module)
    return module


fuzz = _load()


def quiet(_line: str) -> None:
    pass


def run(tmp_path: Path, name: str, steps: int = STEPS, **kwargs) -> dict:
    kwargs.setdefault("chunk_steps", 5_000)
    return fuzz.campaign(steps, SEED, tmp_path / f"{name}.json", log=quiet, **kwargs)


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    folder = tmp_path_factory.mktemp("straight")
    return run(folder, "summary"), folder


def test_a_campaign_counts_every_step_and_episode(straight):
    summary, folder = straight
    written = json.loads((folder / "summary.json").read_text())
    assert written["env_steps"] == summary["env_steps"]
    lines = [json.loads(x) for x in (folder / "summary.cases.jsonl").read_text().splitlines()]
    assert sum(line["env_steps"] for line in lines if line["env_steps"]) == summary["env_steps"]
    assert sum(line["episodes"] for line in lines) == summary["episodes_checked"] > 0
    # the last case runs only the steps that reach the target (less than one vector step over)
    assert STEPS <= summary["env_steps"] < STEPS + max(fuzz.COLUMN_COUNTS)
    assert summary["complete"] and summary["next_case"] == len(lines)
    assert sum(summary["episodes_by_class"].values()) == summary["episodes_checked"]
    assert sum(c["episodes"] for c in summary["bands"].values()) == summary["episodes_checked"]
    numerics = summary["ledger_by_numerics"].values()
    assert sum(c["episodes"] for c in numerics) == summary["episodes_checked"]
    assert sum(c["failures"] for c in numerics) == summary["failures"]["count"]
    assert summary["provenance"]["version"] == __version__
    assert summary["throughput_env_steps_per_s"]["stepping"] > 0


class Killed(BaseException):
    pass


def kill_after_first_chunk(_line: str) -> None:
    raise Killed  # the log line follows the checkpoint, as a kill after it would


def test_a_killed_campaign_resumes_to_the_same_result(straight, tmp_path):
    with pytest.raises(Killed):
        fuzz.campaign(STEPS, SEED, tmp_path / "resumed.json", chunk_steps=5_000,
                      log=kill_after_first_chunk)  # fmt: skip
    checkpoint = json.loads((tmp_path / "resumed.checkpoint.json").read_text())
    assert 5_000 <= checkpoint["env_steps"] < STEPS
    resumed = run(tmp_path, "resumed")  # the same --out: continues from the checkpoint
    done, _ = straight
    for key in ("env_steps", "vector_steps", "next_case", "episodes_checked", "bands",
                "worst_ledger", "finding_counts", "failures", "clipped_actions"):  # fmt: skip
        assert resumed[key] == done[key], key


def test_replay_reproduces_the_worst_episode(straight):
    summary, _ = straight
    worst = summary["worst_ledger"][0]
    steps = summary["case_configs"][str(worst["case"])]["vector_steps"]
    again = fuzz.replay(SEED, worst["case"], steps, fuzz.LEDGER_TOLERANCE)
    assert again["worst_ledger"]["energy_balance_error"] == worst["energy_balance_error"]
    assert again["worst_ledger"]["column"] == worst["column"]


def test_every_ledger_above_the_tolerance_is_a_finding(tmp_path):
    summary = run(tmp_path, "strict", steps=30_000, tol=0.0)
    assert summary["episodes_checked"] > 0
    assert summary["finding_counts"]["ledger"] == summary["episodes_checked"]
    violations = sum(c["ledger_violations"] for c in summary["bands"].values())
    assert violations == summary["episodes_checked"]


def test_an_exception_is_a_finding_and_the_campaign_goes_on(tmp_path, monkeypatch):
    real_step = QuarterCarRSAVectorEnv.step
    calls = {"n": 0}

    def failing_step(self, actions):
        calls["n"] += 1
        if calls["n"] == 5:
            raise FloatingPointError("injected")
        return real_step(self, actions)

    monkeypatch.setattr(QuarterCarRSAVectorEnv, "step", failing_step)
    summary = run(tmp_path, "exception", steps=3_000)
    (finding,) = [f for f in summary["findings"] if f["kind"] == "exception"]
    assert "FloatingPointError: injected" in finding["message"]
    assert finding["vector_step"] == 4
    assert summary["env_steps"] >= 3_000  # later cases ran


def test_non_finite_infos_are_found_and_open_circuit_is_not():
    n = 3
    infos = {
        "reward_comfort": np.array([0.0, np.nan, 1.0]),
        "_reward_comfort": np.ones(n, bool),
        "load_resistance_ohm": np.array([np.inf, 0.3, 1.0]),  # inf: open circuit, documented
        "final_info": {"episode_metrics": {"vdv": np.array([1.0, 2.0, np.inf])}},
        "final_obs": np.array([None, np.array([0.0, np.nan]), None], dtype=object),
        "failure": np.array([None, "stroke", None], dtype=object),
    }
    assert fuzz.bad_info_columns(infos) == [
        ("reward_comfort", [1]),
        ("final_info.episode_metrics.vdv", [2]),
        ("final_obs", [1]),
    ]
    infos = {"load_resistance_ohm": np.array([np.nan, -1.0, np.inf])}
    assert fuzz.bad_info_columns(infos) == [("load_resistance_ohm", [0, 1])]


def test_drawn_configs_are_valid_and_span_the_envelope():
    short_circuit = fuzz.short_circuit_dampings()
    rng = np.random.default_rng(0)
    configs = [fuzz.draw_config(rng, short_circuit)[0] for _ in range(300)]
    refused = 0
    for config in configs:
        shortest = fuzz.limits.MIN_EPISODE_DURATION_S
        rk4 = config["simulation"]["integrator"] == "rk4"
        offered = rk4 and config["episode_duration_s"] >= shortest
        if offered:
            fuzz.QuarterCarEnvConfig.model_validate(config)  # raises if the fuzzer drew wrong
        else:  # drawn rarely on purpose, to probe the refusals
            refused += 1
            with pytest.raises(ValidationError):
                fuzz.QuarterCarEnvConfig.model_validate(config)
    assert 0 < refused < 60
    speeds = np.array([c["speed_range_m_s"] for c in configs])
    assert speeds.min() == 1.0 and speeds.max() == 50.0
    assert {cls for c in configs for cls in c["road_classes"]} == set("ABCDEFGH")
    assert {c["simulation"]["integrator"] for c in configs} == {"rk4", "heun", "euler"}


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_each_episode_is_credited_to_its_own_road_class_and_speed(mode):
    """The (class, speed) the fuzzer files an episode under are those the single env seeded
    like the column draws for that episode (with SAME_STEP the task already holds the next
    episode's when the ending step returns)."""
    case = fuzz.CaseRun(SEED, 0, fuzz.short_circuit_dampings(), fuzz.LEDGER_TOLERANCE)
    steps = 25  # 1 s episodes (the shortest allowed) of 40 ms steps
    case.config_dict = {
        **case.config_dict,
        "road_classes": list("ABCDEFGH"),
        "speed_range_m_s": [1.0, 50.0],
        "episode_duration_s": 1.0,
        "simulation": {"physics_step_s": 1e-3, "control_interval_s": 0.04},
        "termination": {"on_end_stop_hit": False},
    }
    result = case.run(max_vector_steps=4 * steps + (mode == "NextStep") * 4, autoreset=mode)
    for column in (0, 1):
        filed = [(r[0], r[8]) for r in result["episodes"] if r[4] == column]
        assert len(filed) >= 4
        lengths = [r[9] for r in result["episodes"] if r[4] == column]
        assert lengths == pytest.approx([1.0] * len(filed), rel=1e-12)
        env = QuarterCarRSAEnv(case.config_dict)
        _, info = env.reset(seed=result["env_seed"] + column)
        for road_class, speed in filed:
            assert (road_class, speed) == (info["road_class"], info["speed_m_s"])
            for _ in range(steps):  # the episode's steps
                env.step(np.zeros(1, np.float32))
            _, info = env.reset()  # the streams go on, as at an autoreset
