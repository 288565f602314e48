"""The baseline tuning (studies/tuning.py): its objective on a small grid, the gains file
round trip, and the refusals."""

from __future__ import annotations

import numpy as np
import pytest

from regen_suspension.studies import tuning


def test_the_tuned_point_is_the_least_a_w_with_no_less_harvest(tmp_path, monkeypatch):
    monkeypatch.setattr(tuning, "FIXED_SWEEP_N_S_PER_M", (170.0, 400.0))
    grid = {"skyhook-on-off": {"min_damping_n_s_per_m": (100.0, 230.0),
                               "max_damping_n_s_per_m": (500.0, 2500.0)}}  # fmt: skip
    scores = []
    real = tuning.rollout

    def recording(preset, car, law, *args):
        metrics = real(preset, car, law, *args)
        scores.append((law, metrics))
        return metrics

    monkeypatch.setattr(tuning, "rollout", recording)
    result = tuning.tune(grid, seeds=2, duration_s=3.0, warmup_s=1.0)
    fixed = [(c, m) for c, (_, m) in zip((170.0, 400.0), scores[:2], strict=True)]
    best_c, best = min(fixed, key=lambda item: item[1]["weighted_rms_accel"].mean())
    floor = best["mean_harvested_power_w"].mean()
    assert result["fixed_load"]["best_damping_n_s_per_m"] == best_c
    points = [(law, m["weighted_rms_accel"].mean(), m["mean_harvested_power_w"].mean())
              for law, m in scores[2:]]  # fmt: skip
    feasible = [p for p in points if p[2] >= floor]
    # feasibility first: the least a_w that meets the floor, else the least shortfall
    chosen = (
        min(feasible, key=lambda p: p[1])[0] if feasible else max(points, key=lambda p: p[2])[0]
    )
    law = result["laws"]["skyhook-on-off"]
    assert law["gains"] == {"min_damping_n_s_per_m": chosen.min_damping_n_s_per_m,
                            "max_damping_n_s_per_m": chosen.max_damping_n_s_per_m}  # fmt: skip
    assert law["points"] == len(scores) - 2 >= 4  # the grid, then steps past its edges
    path = tuning.write_baselines(result, tmp_path / "baselines.yaml")
    assert tuning.load_baselines(path) == {"skyhook-on-off": law["gains"]}
    assert "disjoint from the evaluation" in path.read_text()


def test_unknown_laws_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown laws"):
        tuning.tune({"sky": {}}, seeds=2, duration_s=1.0)
    bad = tmp_path / "bad.yaml"
    bad.write_text("laws:\n  sky:\n    gains: {}\n")
    with pytest.raises(ValueError, match="unknown laws"):
        tuning.load_baselines(bad)


def test_the_search_steps_past_a_grid_edge_to_an_interior_optimum():
    from regen_suspension.control.controllers import SkyhookOnOff

    calls = []

    def bowl(gains):  # least a_w at floor 60, ceiling 900; harvest grows with the floor
        calls.append(gains)
        a_w = np.log(gains["min_damping_n_s_per_m"] / 60) ** 2
        a_w += np.log(gains["max_damping_n_s_per_m"] / 900) ** 2
        return {"weighted_rms_accel": a_w, "mean_harvested_power_w": gains["min_damping_n_s_per_m"]}

    grid = {"min_damping_n_s_per_m": (200.0, 300.0), "max_damping_n_s_per_m": (400.0, 600.0)}
    result = tuning.search_gains(SkyhookOnOff, grid, bowl, floor_w=0.0)
    gains = result["gains"]
    assert gains["max_damping_n_s_per_m"] == pytest.approx(900.0)  # 400 -> 600 -> 900: found
    assert gains["min_damping_n_s_per_m"] < 100.0 and result["at_grid_edge"] == []
    assert result["feasible"] and result["points"] == len(calls)
    # a harvest floor: the least a_w among the points that meet it
    floored = tuning.search_gains(SkyhookOnOff, grid, bowl, floor_w=150.0)
    assert floored["gains"]["min_damping_n_s_per_m"] >= 150.0
    # none feasible: the search climbs towards the floor (the least shortfall), not to least a_w
    wide = {**grid, "max_damping_n_s_per_m": (2000.0, 3000.0)}
    unreachable = tuning.search_gains(SkyhookOnOff, wide, bowl, floor_w=1e6)
    assert not unreachable["feasible"]
    assert unreachable["gains"]["min_damping_n_s_per_m"] > 1000.0
    # another objective: the groundhook's tyre load
    other = tuning.search_gains(
        SkyhookOnOff,
        grid,
        lambda g: {**bowl(g), "tyre": g["max_damping_n_s_per_m"]},
        floor_w=0.0,
        objective="tyre",
    )
    assert other["gains"]["max_damping_n_s_per_m"] < 400.0
