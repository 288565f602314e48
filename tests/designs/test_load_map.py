"""The damping-to-load map (designs.load_map) against the absorber's force, compiled and numpy,
at random strokes and loads; and the environment's action map built on it."""

from __future__ import annotations

import numpy as np
import pytest

from regen_suspension.designs.load_map import LoadMap
from regen_suspension.designs.presets import RSA_PRESETS, RsaPreset
from regen_suspension.engine.dynamics import port_batch
from regen_suspension.envs.spec import QuarterCarEnvConfig
from regen_suspension.envs.task import QuarterCarTask
from regen_suspension.models.absorber import Friction, RegenerativeAbsorber
from regen_suspension.models.gears import EpicyclicGear
from regen_suspension.models.quarter_car import Installation, QuarterCar

PRESETS = list(RSA_PRESETS)


def _strokes_and_loads(preset: RsaPreset, n: int, seed: int):
    """Random strokes over the travel the solid end stops allow, random loads (0 and inf
    included): the states a controller meets."""
    rng = np.random.default_rng(seed)
    stops, inst = QuarterCar().end_stops, preset.installation
    reach = stops.bump_travel_m + stops.solid_penetration_m
    x = inst.static_stroke_m + inst.motion_ratio * rng.uniform(-reach, reach, n)
    load = 10.0 ** rng.uniform(-3, 3, n)
    load[:2] = 0.0, np.inf
    return x, load


def _ideal(preset: RsaPreset) -> RsaPreset:
    """The preset without rectifier threshold, converter onset, gear drag and linkage
    friction, its mesh loss on the generator torque (the transmitted-torque model's smoothed
    sign is not linear below the friction's smoothing velocity): the force is then linear in
    the stroke rate but for the even v^2 term."""
    absorber = preset.absorber
    gen = absorber.generator.model_copy(update={"threshold_voltage_v": 0.0})
    if gen.converter is not None:
        onset = {"minimum_input_voltage_v": 0.0}
        gen = gen.model_copy(update={"converter": gen.converter.model_copy(update=onset)})
    no_drag = {"drag_torque_nm": 0.0, "drag_viscous_n_m_s": 0.0}
    gear = EpicyclicGear(stages=tuple(s.model_copy(update=no_drag) for s in absorber.gear.stages))
    absorber = absorber.model_copy(update={"generator": gen, "friction": Friction(), "gear": gear})
    return RsaPreset(absorber, preset.installation, preset.nominal_load_resistance_ohm, "ideal")


@pytest.mark.parametrize("name", PRESETS)
def test_damping_is_the_compiled_force_slope_at_the_wheel(name):
    """Central difference of the kernel's absorber force (dynamics.port_batch) at a small
    stroke rate: the v^2 term is even and cancels, so the slope is exact to round-off."""
    preset = _ideal(RSA_PRESETS[name]())
    kind, ap = preset.absorber.kernel_parameters()
    x, load = _strokes_and_loads(preset, 2000, seed=1)
    mr = preset.installation.motion_ratio
    rate = 1e-3  # stroke rate (m/s)

    def force(v):
        n = x.size
        return port_batch(kind, ap, load, x, np.full(n, v), np.zeros(n))[:, 1]

    reference = mr * mr * (force(-rate) - force(rate)) / (2 * rate)  # N s/m at the wheel
    mapped = LoadMap.of(preset).damping_n_s_per_m(load, x)
    assert mapped[1] == 0.0 and reference[1] == 0.0  # open circuit
    scale = LoadMap.of(preset).short_circuit_damping_n_s_per_m(x)
    assert np.max(np.abs(mapped - reference) / scale) < 3e-15  # achieved 8.4e-16


@pytest.mark.parametrize("name", PRESETS)
def test_damping_is_the_numpy_force_slope_with_threshold_and_friction(name):
    """The shipped preset as it is (threshold, Coulomb friction, mesh loss): the slope of the
    odd part of RegenerativeAbsorber.evaluate between two wheel rates above the threshold,
    where the threshold's offset and the saturated Coulomb force cancel."""
    preset = RSA_PRESETS[name]()
    absorber, mr = preset.absorber, preset.installation.motion_ratio
    x, load = _strokes_and_loads(preset, 500, seed=2)
    load_map = LoadMap.of(preset)
    # above the threshold and where the smoothed Coulomb forces (linkage, gear drag and the
    # transmitted-torque mesh friction) have saturated: tanh(20) = 1 in floating point
    saturated = 20.0 * absorber.friction.smoothing_velocity_m_s / mr
    slow = max(5.0 * float(np.max(load_map.threshold_rate_m_s(x))), saturated)
    fast = 2.0 * slow

    def odd_force(wheel_rate):
        up = absorber.evaluate(x, mr * wheel_rate, 0.0, load).force_n
        down = absorber.evaluate(x, -mr * wheel_rate, 0.0, load).force_n
        return mr * (down - up) / 2  # at the wheel, opposing the motion

    reference = (odd_force(fast) - odd_force(slow)) / (fast - slow)
    # the gears' viscous drag is a damping the load does not set: (Σ ρ_k² c_k) (g MR)²
    _, viscous = absorber.gear.drag_at_input
    g, _ = absorber.mechanism.transmission(x)
    reference -= viscous * (g * mr) ** 2
    mapped = load_map.damping_n_s_per_m(load, x)
    scale = load_map.short_circuit_damping_n_s_per_m(x)
    # the map holds within the current rating (above it the converter lowers the current)
    current = absorber.evaluate(x, mr * fast, 0.0, load).generator.current_a
    rated = absorber.generator.rated_current_a or np.inf
    within = np.abs(current) < rated * (1 - 1e-12)
    assert within.mean() > 0.9
    # on the transmitted torque, the mesh friction also acts on the even inertial torque
    # J_d g' x'²: where that exceeds the generator's (light loads) the odd part of μ|T_t| is
    # not μ r T_e (0.4 N s/m at most here, 1.2e-4 of the short-circuit damping)
    transmitted = absorber.gear.loss_model == "transmitted_torque"
    tolerance = 3e-4 if transmitted else 7e-14  # achieved 1.2e-4 / 2.1e-14
    assert np.max(np.abs(mapped - reference)[within] / scale[within]) < tolerance


def test_the_map_follows_the_stroke_and_inverts():
    preset = RSA_PRESETS["vehicle"]()
    load_map = LoadMap.of(preset)
    x, load = _strokes_and_loads(preset, 400, seed=3)
    damping = load_map.damping_n_s_per_m(load, x)
    assert np.allclose(load_map.load_resistance_ohm(damping, x), load, rtol=1e-12, atol=1e-15)
    low, high = load_map.damping_band_n_s_per_m(x)
    assert np.all(low == 0.0) and np.all(high == load_map.damping_n_s_per_m(0.0, x))
    assert np.all(load_map.load_resistance_ohm(high, x) == 0.0)
    assert np.all(load_map.load_resistance_ohm(low, x) == np.inf)
    # g, and with it the damping at a given load, changes by about 2x over the travel
    at_static = load_map.damping_n_s_per_m(load, preset.installation.static_stroke_m)
    ratio = damping[2:] / at_static[2:]
    assert ratio.min() < 0.85 and ratio.max() > 1.4
    # the default stroke is the installation's static stroke; x = x0 + MR s
    raised = LoadMap(
        absorber=preset.absorber, installation=Installation(motion_ratio=0.8, static_stroke_m=0.01)
    )
    assert raised.damping_n_s_per_m(0.3) == raised.damping_n_s_per_m(0.3, 0.01)
    assert raised.damping_n_s_per_m(0.3) != load_map.damping_n_s_per_m(0.3)
    assert raised.stroke_m(0.05) == pytest.approx(0.01 + 0.8 * 0.05, rel=1e-15)


def test_errors_name_the_argument_and_the_band():
    load_map = LoadMap.of(RSA_PRESETS["vehicle"]())
    short = float(load_map.short_circuit_damping_n_s_per_m())
    with pytest.raises(ValueError, match=r"damping_n_s_per_m=5000 N s/m is outside the band "
                                         r"the load realizes at stroke 0 m: 0 \(open circuit\) to "
                                         rf"{short:.6g} N s/m"):  # fmt: skip
        load_map.load_resistance_ohm([100.0, 5000.0])
    with pytest.raises(ValueError, match=r"damping_n_s_per_m=-1 "):
        load_map.load_resistance_ohm(-1.0)
    with pytest.raises(ValueError, match="damping_n_s_per_m must be finite"):
        load_map.load_resistance_ohm(np.nan)
    with pytest.raises(ValueError, match="load_resistance_ohm must be >= 0"):
        load_map.damping_n_s_per_m([1.0, -0.5])
    with pytest.raises(ValueError, match="outside the open stroke interval"):
        load_map.damping_n_s_per_m(1.0, stroke_m=0.2)  # past the toggle
    with pytest.raises(ValueError, match="load-controlled generator"):
        LoadMap(absorber=RegenerativeAbsorber())  # the paper's test-bench generator
    with pytest.raises(TypeError, match="installation must be an Installation"):
        LoadMap(RSA_PRESETS["vehicle"]().absorber, {"motion_ratio": 0.8})


@pytest.mark.parametrize("name", PRESETS)
def test_the_env_action_map_is_the_physics_map_at_the_static_stroke(name):
    task = QuarterCarTask(QuarterCarEnvConfig(rsa_preset=name), 1)
    load_map = LoadMap.of(RSA_PRESETS[name]())
    lo, hi = task.damping_range
    assert (lo, hi) == (0.0, float(load_map.short_circuit_damping_n_s_per_m()))
    actions = np.linspace(-1.0, 1.0, 41)
    wanted = lo + 0.5 * (actions + 1.0) * (hi - lo)
    loads = task.load_resistance(actions)
    assert np.array_equal(loads, load_map.load_resistance_ohm(wanted))  # the same formula
    assert loads[0] == np.inf and loads[-1] == 0.0
    assert np.allclose(load_map.damping_n_s_per_m(loads), wanted, rtol=1e-12, atol=1e-9)
