"""The duty experiment (issue 8's sizing data): its differences against the simulator's own
sensors, the difference formulas against closed forms, and its outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from regen_suspension.cli import main
from regen_suspension.designs.presets import vehicle_scale_rsa
from regen_suspension.engine.layout import N_TRACE, SENSOR_NAMES, TRACE_NAMES
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator
from regen_suspension.studies.duty import RPM_PER_RAD_S, duty_samples, run_duty, stroke_derivatives


def test_stroke_derivatives_are_exact_for_a_quadratic():
    t = np.arange(50) * 1e-3
    x = 0.02 + 0.3 * t - 4.0 * t * t
    rate, acceleration = stroke_derivatives(x, 1e-3)
    assert rate == pytest.approx(0.3 - 8.0 * t[1:-1], rel=0, abs=1e-12)
    assert acceleration == pytest.approx(np.full(48, -8.0), rel=1e-6)


@pytest.mark.parametrize("road_class", ["C", "E"])
def test_generator_speed_from_the_stroke_matches_the_simulators_sensor(road_class):
    """The kernel's rotor speed (its own port, from its state) at each interval's end against
    the absorber model applied to the differenced stroke record: 0.10 % (C) and 0.15 % (E)
    rms achieved."""
    preset = vehicle_scale_rsa()
    sim = QuarterCarSimulator(preset.absorber, installation=preset.installation)
    road = IsoRoad(road_class=road_class).profile(20.0 * 12, np.random.default_rng(1))
    sim.reset(road, 20.0)
    sub, steps = sim.config.substeps, 1000
    trace = np.zeros((1, sub, N_TRACE))
    stroke, sensor = [], []
    for _ in range(steps):
        sim.step(0.3, trace=trace)
        stroke.append(trace[0, :, TRACE_NAMES.index("stroke_m")].copy())
        sensor.append(sim.sensors[0, SENSOR_NAMES.index("rotor_speed_rad_s")])
    samples = duty_samples(preset, np.concatenate(stroke), sim.config.physics_step_s, 0.3)
    # the state after interval k is the first sample of interval k + 1 (aligned: index - 1)
    from_stroke = samples["generator_speed_rpm"][np.arange(1, steps) * sub - 1] / RPM_PER_RAD_S
    reference = np.array(sensor[:-1])
    error = np.sqrt(np.mean((from_stroke - reference) ** 2) / np.mean(reference**2))
    assert error < 5e-3, error


def test_duty_command_writes_its_set_with_provenance(tmp_path):
    out = tmp_path / "duty"
    arguments = ["duty", "--out", str(out), "--duration", "2", "--roads", "1"]
    result = CliRunner().invoke(main, arguments)
    assert result.exit_code == 0, result.output
    data = json.loads((out / "results.json").read_text())
    assert data["provenance"]["version"] and len(data["duty"]["cases"]) == 15
    readme = (out / "README.md").read_text()
    assert "| D | 0 |" in readme and "commit" in readme
    for case in data["duty"]["cases"]:  # the rating caps the machine torque: 150 A x 0.06 N m/A
        assert case["generator_torque_nm"]["max"] <= 9.0 + 1e-9


def test_short_circuit_loads_the_gears_most_on_a_rough_road():
    """Short circuit damps hardest: more torque at the machine and the first stage, less
    speed, than at 3 ohm (class D, the same roads)."""
    duty = run_duty(classes=("D",), loads_ohm=(0.0, 3.0), duration_s=5.0, seeds=1)
    short, high = duty["cases"]
    assert short["generator_torque_nm"]["p99"] > 2 * high["generator_torque_nm"]["p99"]
    assert short["input_torque_nm"]["p99"] > high["input_torque_nm"]["p99"]
    assert short["generator_speed_rpm"]["p99"] < high["generator_speed_rpm"]["p99"]
