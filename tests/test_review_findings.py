"""Defects a break-it review found in the kernel of 81d6ab2 (the road-work identity, the kink
redo, the lead-in), with the numbers it measured. Two are fixed (a tyre that never presses,
the ledger's scale without road work); three concern the resistive generator's power rating
and inductive armature, options the v1 chain of issue 8 does not use (its converter keeps the
commanded current and brakes the excess power; its current is quasi-static behind the
converter's current loop, docs/physics.md §3.4, §9.2): they stay strict expected failures
here, known limits of those options, so that a fix shows by turning them into passes."""

from __future__ import annotations

import numpy as np
import pytest

from regen_suspension.designs.presets import vehicle_scale_rsa
from regen_suspension.metrics.energy import energy_metrics_from_sums
from regen_suspension.models.quarter_car import QuarterCar
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator, SimulationConfig

LEDGER_TOLERANCE = 1e-4
KNOWN_LIMIT = pytest.mark.xfail(
    strict=True,
    reason="known limit of the legacy generator options (power rating, inductance), unused by "
    "the v1 chain: the ratings' kinks and the inductive armature's quadrature",
)


def _bang_bang_ledger(absorber, vehicle, road_class, speed, car, length_m):
    """Ledger error after 0.2 s of car ``car`` on a road of ``length_m`` seeded as in
    tests/test_fuzz_findings.py::_short_run_ledgers, with its bang-bang loads, run alone."""
    rsa = vehicle_scale_rsa()
    sim = QuarterCarSimulator(absorber, vehicle=vehicle, installation=rsa.installation)
    road = IsoRoad(road_class=road_class).profile(length_m, np.random.default_rng([7, car]))
    sim.reset(road, speed)
    loads = np.random.default_rng(0)
    for _ in range(20):
        sim.step(np.where(loads.random(64) < 0.5, 0.0, np.inf)[car])
    return float(energy_metrics_from_sums(sim.sums())["energy_balance_error"][0])


def _airborne_from_the_start():
    """A car with tyre damping 500 N s/m started on class H at 10 m/s without a lead-in: the
    road falls away faster than k_t δ0 / c_t at its first instant, so the tyre never presses
    over 50 ms (its force is clipped to zero while it is still compressed, then it is off the
    ground)."""
    rsa = vehicle_scale_rsa()
    sim = QuarterCarSimulator(
        rsa.absorber,
        vehicle=QuarterCar(tire_damping_n_s_per_m=500.0),
        installation=rsa.installation,
        config=SimulationConfig(lead_in_s=0.0),
    )
    sim.reset(IsoRoad(road_class="H").profile(40.0, np.random.default_rng([0, 14])), 10.0)
    sums, _ = sim.run(0.05, 0.3)
    assert sums.road_energy_throughput_j[0] == 0.0  # the tyre force is zero throughout
    return sums


def test_a_tyre_that_never_presses_takes_no_work_from_the_road():
    """F = 0 throughout, so ∫ F z_r' dt = 0 exactly (the plain quadrature of 37ffc2c gave 0.0).
    Found: the identity of stages._book_road_work booked k_t δ⁺²/2's exact change plus the
    quadrature of the tyre-loss integrand (-k_t δ δ' on the clipped branch), which do not
    cancel: -5.1e-3 J at 1 ms (-4.7e-7 J at 0.1 ms) against a tyre loss of 24.4 J. Now a
    (sub-)step whose tyre force is zero at every stage books no road work and the tyre's loss
    exactly."""
    sums = _airborne_from_the_start()
    assert abs(sums.energies_j["road_input"][0]) <= 1e-9, sums.energies_j["road_input"][0]


def test_the_ledger_error_is_finite_when_the_road_does_no_work():
    """energy_balance_error is |residual| / ∫|F z_r'| dt: with no throughput it is inf (the
    residual is -6e-6 J, the tyre loss's quadrature against the exact elastic change). The
    same on 37ffc2c; reachable with c_t > 0 and lead_in_s = 0. Now the scale is the energy that
    moved (dissipated plus |ΔE|) where the road did no work."""
    error = energy_metrics_from_sums(_airborne_from_the_start())["energy_balance_error"][0]
    # finite, and not a blind 0: the residual (the absorber's quadrature) is 1.7e-8 of it
    assert 0.0 < error <= LEDGER_TOLERANCE, error


@KNOWN_LIMIT
def test_an_inductive_armature_switched_bang_bang_closes_the_ledger():
    """The vehicle preset with L = 0.25 mH, the default configuration (1 ms, lead-in 0.1 s),
    class H at 10 m/s, the load switched at random between short and open circuit every 10 ms
    (as tests/test_fuzz_findings.py::_short_run_ledgers, car 45 of its 64): after 0.2 s the
    ledger error is 7.7e-4 (8.7e-4 on 37ffc2c; 2.5e-6 at 0.1 ms; 5.4e-6 without inductance).
    Switching between 0 and 3 ohm instead gives 4.5e-4: the harvested energy is the quadrature
    of the armature's power over the ETDRK4 stages, whose current re-settles within the step
    after every switch (λh = 0.5 at short circuit, 12 at 3 ohm). Of 54 such 64-car runs (c_t
    0/150/500, classes F and H, 10-50 m/s, 0.2-1.5 s) 16 exceeded 1e-4, worst 1.2e-3."""
    rsa = vehicle_scale_rsa()
    machine = rsa.absorber.generator.model_copy(update={"inductance_h": 2.5e-4})
    absorber = rsa.absorber.model_copy(update={"generator": machine})
    error = _bang_bang_ledger(absorber, QuarterCar(), "H", 10.0, 45, 32.0)
    assert error <= LEDGER_TOLERANCE, error


@KNOWN_LIMIT
def test_a_rating_change_within_a_step_closes_the_ledger():
    """The generator's ratings are kinks of the absorber's force (unconstrained, 150 A, 2 kW)
    that step_size._branches does not sign, so a step that crosses one is not redone. Here
    (class H at 25 m/s on a 32 m road, the default configuration, c_t = 500 N s/m, bang-bang
    as _short_run_ledgers, car 27 of its 64, the wheel airborne) one 1 ms step ending at
    104 ms, passing from the power rating (91 A) to the current rating (150 A), adds 2.8e-3 J
    to the ledger's residual (the rest of the run -3.4e-4 J; throughput 14.8 J): the error is
    1.6e-4; at 0.1 ms 3.4e-7; with the ratings out of reach (1e5 A, 1 GW) 1.5e-5. With the
    preset tyre (c_t = 0) the run's error is 2.3e-5. Of 324 such 64-car runs (c_t 0/150/500,
    classes F-H, 10-50 m/s, roads of 16-128 m, 0.2 s) five were over 1e-4, each at such a
    step (wheel airborne, power to current rating); this one the worst."""
    car = QuarterCar(tire_damping_n_s_per_m=500.0)
    error = _bang_bang_ledger(vehicle_scale_rsa().absorber, car, "H", 25.0, 27, 32.0)
    assert error <= LEDGER_TOLERANCE, error


@KNOWN_LIMIT
def test_an_inductive_armature_at_its_current_rating_matches_dop853():
    """The 12 cm bump of test_kernel_independent at 12 m/s with L = 0.25 mH (no diode
    threshold, so that DOP853's step control does not stall): the current reaches its 150 A
    rating, where di/dt jumps to zero (generator.inductive_current_split) inside a step that
    is not redone; at 1 ms it overshoots to 151.7 A and stays there. States against DOP853:
    1.2e-3 at 1 ms and 2.7e-4 at 0.1 ms (first order); with the rating out of reach (1e5 A,
    1 GW) 5.0e-6 and 6.0e-7. Bound: the 1 ms bound of the non-inductive test (1e-4)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_kernel_independent import _deviations, _reference_run

    from regen_suspension.models.road import BumpRoad

    rsa = vehicle_scale_rsa()
    machine = rsa.absorber.generator.model_copy(
        update={"inductance_h": 2.5e-4, "threshold_voltage_v": 0.0}
    )
    absorber = rsa.absorber.model_copy(update={"generator": machine})
    road = BumpRoad(height_m=0.12, length_m=0.5, position_m=2.0).profile(20.0, 0.01)
    config = SimulationConfig(control_interval_s=0.01)
    sim = QuarterCarSimulator(absorber, installation=rsa.installation, config=config)
    sim.reset(road, 12.0)
    reference = _reference_run(sim, 0.3, 0.6)
    sim.run(0.6, 0.3)
    assert np.max(np.abs(reference.y[4])) >= 150.0 - 1e-6  # the rating binds
    states, _ = _deviations(sim, reference)
    assert states <= 1e-4, states
