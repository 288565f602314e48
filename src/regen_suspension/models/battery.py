"""The 12 V battery the regeneration unit charges through its converter."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from ..common.config import FrozenModel


class Battery(FrozenModel):
    """A battery charged through a DC-DC converter of constant efficiency.

    The converter input is the generator's load (the harvested power); the battery receives
    ``converter_efficiency`` of it. A full battery accepts nothing more: the surplus is dumped
    and reported as curtailed energy (the damping the generator provides is unchanged). A
    negative harvest (a modelled converter's standby) discharges it, down to empty; beyond
    that the vehicle's network supplies it, reported as negative curtailed energy.
    """

    nominal_voltage_v: float = Field(12.0, gt=0)
    capacity_ah: float = Field(60.0, gt=0, description="charge capacity (A h)")
    initial_state_of_charge: float = Field(0.5, ge=0, le=1)
    converter_efficiency: float = Field(0.95, gt=0, le=1)

    @property
    def capacity_j(self) -> float:
        """Energy capacity at the nominal voltage (J)."""
        return self.nominal_voltage_v * self.capacity_ah * 3600.0

    def charge(self, state_of_charge, harvested_energy_j):
        """New state of charge, energy stored (J) and energy curtailed (J) after receiving
        ``harvested_energy_j`` at the converter input. Arrays or floats."""
        delivered = self.converter_efficiency * np.asarray(harvested_energy_j, dtype=np.float64)
        soc = np.asarray(state_of_charge, dtype=np.float64)
        stored = np.maximum(np.minimum(delivered, (1.0 - soc) * self.capacity_j),
                            -soc * self.capacity_j)  # fmt: skip
        return state_of_charge + stored / self.capacity_j, stored, delivered - stored
