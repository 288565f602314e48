"""What the kernel records: the deepest solid penetration found between the samples, the largest
deflection and the stop hits, and the sensors as the state at the end of each interval."""

from __future__ import annotations

import numpy as np
import pytest
from dop853_reference import dop853

from regen_suspension.designs.presets import vehicle_scale_rsa
from regen_suspension.engine import layout as L
from regen_suspension.models.quarter_car import EndStops, QuarterCar
from regen_suspension.models.road import BumpRoad, IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator

PRESET = vehicle_scale_rsa()


@pytest.mark.parametrize("deepest_side", ["bump", "rebound"])
def test_deepest_solid_penetration_is_found_between_the_samples(deepest_side):
    """The solid contact rings at about 2 kHz, faster than the 1 ms physics samples: the
    deepest penetration into it, on either stop, must come from the sub-steps, as DOP853's
    dense solution finds it. A bump drives the wheel into the bump stop's solid contact; with
    20 mm of rebound travel the rebound after it goes deeper into the rebound stop's."""
    travel = 0.075 if deepest_side == "bump" else 0.02
    car = QuarterCar(end_stops=EndStops(rebound_travel_m=travel))
    road = BumpRoad(height_m=0.12, length_m=0.5, position_m=2.0).profile(20.0, 0.01)
    sim = QuarterCarSimulator(PRESET.absorber, vehicle=car, installation=PRESET.installation)
    sim.reset(road, 12.0)
    load, t_end = 0.3, 0.6
    reference = dop853(sim, load, t_end)
    sums, trace = sim.run(t_end, load, record=True)
    stops = car.end_stops

    def depths(s):  # into the bump and the rebound stop's solid contact (m)
        beyond = np.array([-stops.bump_travel_m - s, s - stops.rebound_travel_m])
        return beyond - stops.solid_penetration_m

    # the dense solution on a 0.1 us grid around DOP853's deepest step point
    t_peak = reference.t[np.argmax(np.max(depths(reference.y[L.ZS] - reference.y[L.ZU]), 0))]
    dense = reference.sol(np.linspace(t_peak - 2e-4, t_peak + 2e-4, 4001))
    dense = depths(dense[L.ZS] - dense[L.ZU])
    deepest = np.max(dense)
    assert ["bump", "rebound"][np.argmax(np.max(dense, axis=1))] == deepest_side
    # achieved 1.2e-4 (bump), 2.1e-4 (rebound)
    assert sums.max_solid_penetration_m[0] == pytest.approx(deepest, rel=6e-4)
    # the physics samples alone see 71 % (bump), 69 % (rebound) of it
    deflection = trace["deflection_m"][0]
    assert np.max(depths(deflection)) < 0.8 * deepest
    # the statistics over the samples: the largest |s| (in compression with the short rebound
    # travel, in extension with the other), and the hits (entries into contact) of each stop
    assert sums.max_deflection[0] == np.max(np.abs(deflection))
    assert (-np.min(deflection) > np.max(deflection)) == (deepest_side == "rebound")
    contacts = (deflection < -stops.bump_travel_m, deflection > stops.rebound_travel_m)
    for hits, contact in zip((sums.bump_stop_hits, sums.rebound_stop_hits), contacts, strict=True):
        entries = np.count_nonzero(np.diff(contact.astype(int)) == 1) + int(contact[0])
        assert hits[0] == entries > 0


def test_sensors_are_the_state_at_the_end_of_each_interval():
    """At 10 m/s a 10 ms interval ends on a road sample (every 0.1 m): the sensors after each
    step read that sample's elevation, the deflection and rate of the state, the tyre force
    k_t (δ0 + z_r - z_u) and the stroke x0 + MR s, all at the interval's end."""
    installation = PRESET.installation
    car = QuarterCar()
    road = IsoRoad(road_class="D").profile(30.0, np.random.default_rng(4), spacing_m=0.01)
    sim = QuarterCarSimulator(PRESET.absorber, vehicle=car, installation=installation)
    sim.reset(road, 10.0)
    road = road.blended_in(0.0, 10.0 * sim.config.lead_in_s)  # the road as driven
    names = {name: j for j, name in enumerate(L.SENSOR_NAMES)}
    for k in range(1, 101):
        sim.step(0.3)
        sensors, y = sim.sensors[0], sim.y[0]
        s = y[L.ZS] - y[L.ZU]
        z_r = road.elevation_m[10 * k]
        assert sensors[names["road_m"]] == pytest.approx(z_r, rel=1e-12, abs=1e-15)
        assert sensors[names["deflection_m"]] == s
        assert sensors[names["deflection_rate_m_s"]] == y[L.VS] - y[L.VU]
        tyre = car.tire_stiffness_n_per_m * (car.static_tire_compression_m + z_r - y[L.ZU])
        assert sensors[names["tire_force_n"]] == pytest.approx(max(tyre, 0.0), rel=1e-12)
        stroke = installation.static_stroke_m + installation.motion_ratio * s
        assert sensors[names["stroke_m"]] == pytest.approx(stroke, rel=1e-15, abs=1e-18)
