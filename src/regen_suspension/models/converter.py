"""The power converter between the machine and the battery: resistor emulation, its losses, a
minimum input voltage, the battery's charge limit and a brake path (``docs/physics.md`` §9).

The converter (a three-phase active rectifier feeding the vehicle's 48 V bus) regulates the
machine current to the law of an emulated load resistance R_L: ``i = sign(e) max(|e| - V_d -
V_min, 0) / (R_a + R_L)``. It starts only once its input voltage at zero current (the EMF)
exceeds ``V_min``, and from there draws current in proportion to the excess, so the current
is continuous in the speed. Its losses come out of the power it takes in, so they do not
change the damping it presents; nor does the battery's charge limit: power above it goes to a
brake resistor and the commanded damping is kept. What reaches the battery,

    P_battery = min(v i - P_loss, P_charge),  P_loss = P_standby + R_conv i² + V_sw |i|,
    P_brake   = v i - P_loss - P_battery,

is the harvest that metrics and rewards use; it is negative while the standby power exceeds
what the machine delivers (the converter is powered from the bus whenever the car runs).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from ..common.config import FrozenModel
from ..numerics.formula import formula


@formula
def converter_power_split(input_power, current, standby, r_conv, v_switch, charge_limit):
    """(converter loss W, brake W, battery W) for the power ``input_power`` (W) the converter
    takes in at current ``current`` (A): loss = standby + R_conv i² + V_sw |i|, the battery
    takes what is left up to ``charge_limit`` (W, inf: no limit), the brake the rest (>= 0)."""
    loss = standby + r_conv * current * current + v_switch * np.abs(current)
    battery = np.minimum(input_power - loss, charge_limit)
    return loss, input_power - loss - battery, battery


class Converter(FrozenModel):
    """A resistor-emulating converter from the machine to the battery bus.

    Defaults: none; every figure is a design value (``presets.py`` derives the vehicle's from
    datasheets). Currents are the machine's (dc-equivalent) armature currents.
    """

    bus_voltage_v: float = Field(gt=0, description="battery bus voltage (V)")
    minimum_input_voltage_v: float = Field(
        0.0, ge=0, description="V_min: the EMF (V) below which the converter draws no current"
    )
    standby_power_w: float = Field(
        0.0, ge=0, description="control, gate drive and sensing power, always drawn (W)"
    )
    conduction_resistance_ohm: float = Field(
        0.0, ge=0, description="R_conv: switches and wiring in the current's path (ohm)"
    )
    switching_loss_v: float = Field(
        0.0, ge=0, description="V_sw: switching loss per ampere of input current (W/A = V)"
    )
    charge_current_limit_a: float | None = Field(
        None, gt=0, description="the most the battery takes from this converter (A at the bus)"
    )

    @property
    def charge_power_limit_w(self) -> float:
        """The battery's charge limit at the bus (W); inf for no limit."""
        if self.charge_current_limit_a is None:
            return math.inf
        return self.bus_voltage_v * self.charge_current_limit_a

    def power_split(self, input_power_w, current_a):
        """(converter loss W, brake W, battery W) at the converter's input power (W) and
        current (A), arrays or floats."""
        return converter_power_split(
            np.asarray(input_power_w, dtype=np.float64),
            np.asarray(current_a, dtype=np.float64),
            self.standby_power_w,
            self.conduction_resistance_ohm,
            self.switching_loss_v,
            self.charge_power_limit_w,
        )
