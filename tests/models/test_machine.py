"""The PMSM datasheet machine, its rewinding law and its dc equivalent (docs/physics.md §3.4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from regen_suspension.models.machine import SIEMENS_1FT7044


def test_datasheet_time_constant_is_the_catalogues():
    """Siemens states T_mech = 1.3 ms for the 1FT7044-AK7 (Table 4-8); 3 R_ph J / k_T² from
    its other figures gives 1.28 ms."""
    assert SIEMENS_1FT7044.mechanical_time_constant_s == pytest.approx(1.3e-3, abs=0.05e-3)


def test_rewinding_keeps_torque_time_constants_and_damping_capacity():
    machine = SIEMENS_1FT7044.rewound(0.25)
    assert machine.torque_constant_nm_per_a_rms == pytest.approx(0.22)
    assert machine.phase_resistance_ohm == pytest.approx(0.61 / 16)
    assert machine.phase_inductance_h == pytest.approx(4.2e-3 / 16)
    assert machine.max_current_a_rms == pytest.approx(4 * SIEMENS_1FT7044.max_current_a_rms)
    for name in ("mechanical_time_constant_s",):
        assert getattr(machine, name) == pytest.approx(getattr(SIEMENS_1FT7044, name))
    assert machine.rotor_inertia_kg_m2 == SIEMENS_1FT7044.rotor_inertia_kg_m2
    with pytest.raises(ValueError, match="turns_factor"):
        SIEMENS_1FT7044.rewound(0.0)


def test_rewound_for_the_bus_reaches_the_bus_at_the_controlled_speed():
    """Line-to-line EMF peak √6/3 k_T ω = 0.9 x 48 V at 3600 rpm: k_T = 43.2 / (0.8165 x
    376.99) = 0.14035 N m/A rms."""
    speed = 3600 * 2 * math.pi / 60
    machine = SIEMENS_1FT7044.rewound_for_bus(48.0, speed)
    assert machine.torque_constant_nm_per_a_rms == pytest.approx(0.14035, rel=1e-4)
    assert machine.controlled_speed_rad_s(48.0) == pytest.approx(speed / 0.9)


def test_dc_equivalent_has_the_machines_torque_power_and_loss():
    """At 100 A rms and 300 rad/s: torque k_T I, copper 3 R_ph I², power T ω in the phase
    model; the dc equivalent at i = √3 I gives the same torque, the same EMF power and the
    same copper loss, with no rectifier drop."""
    machine = SIEMENS_1FT7044.rewound(0.16)
    gen = machine.dc_equivalent()
    i_rms, omega = 100.0, 300.0
    out = gen.evaluate(np.array(omega), 0.0)  # short circuit: set the current below instead
    assert float(out.threshold_loss_w) == 0.0
    i_dc = math.sqrt(3) * i_rms
    k, r_a = gen.emf_constant_v_s_per_rad, gen.armature_resistance_ohm
    torque = machine.torque_constant_nm_per_a_rms * i_rms
    assert k * i_dc == pytest.approx(torque)
    assert r_a * i_dc**2 == pytest.approx(3 * machine.phase_resistance_ohm * i_rms**2)
    phase_emf_rms = machine.torque_constant_nm_per_a_rms * omega / 3
    assert k * omega * i_dc == pytest.approx(3 * phase_emf_rms * i_rms)
    assert gen.rated_current_a == pytest.approx(math.sqrt(3) * machine.max_current_a_rms)
    assert k * gen.rated_current_a == pytest.approx(machine.max_torque_nm)
    assert gen.short_circuit_damping_n_m_s == pytest.approx(
        machine.torque_constant_nm_per_a_rms**2 / (3 * machine.phase_resistance_ohm)
    )
    # T_mech from the dc-equivalent fields is the datasheet's
    assert machine.rotor_inertia_kg_m2 * r_a / k**2 == pytest.approx(
        machine.mechanical_time_constant_s
    )
