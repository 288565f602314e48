"""The battery model: its charge bookkeeping (a standby cannot drain an empty pack below empty)."""

from __future__ import annotations

from regen_suspension.designs.presets import BATTERY_48V


def test_the_standby_cannot_drain_the_battery_below_empty():
    """Behind v1's converter the harvest is negative whenever the standby (3 W) exceeds what
    comes in (open circuit: -3 W for ever). Battery.charge books it with no floor: from an
    empty 48 V pack, -100 J leaves a state of charge of -5.6e-5 (the field itself must be in
    [0, 1]), and the energy 'stored' is -100 J that the pack does not have."""
    soc, stored, _ = BATTERY_48V.charge(0.0, -100.0)
    assert float(soc) >= 0.0, (float(soc), float(stored))
