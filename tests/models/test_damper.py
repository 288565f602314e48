"""Passive dampers: linear and the digressive hydraulic TSA."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from regen_suspension.models.damper import HydraulicDamper, LinearDamper


def test_linear_damper():
    assert LinearDamper(coefficient_n_s_per_m=1500).force(0.2) == pytest.approx(-300.0)
    with pytest.raises(ValidationError, match="coefficient_n_s_per_m"):
        LinearDamper(coefficient_n_s_per_m=-1)


def test_hydraulic_damper_characteristic():
    tsa = HydraulicDamper()
    # rebound (extension, v > 0) and compression at 0.5 m/s, from the default slopes
    assert tsa.force(0.5) == pytest.approx(-(3000 * 0.13 + 1200 * 0.37))
    assert tsa.force(-0.5) == pytest.approx(1000 * 0.13 + 400 * 0.37)
    # asymmetric: rebound about three times compression at low speed
    assert tsa.force(0.05) / tsa.force(-0.05) == pytest.approx(-3.0)
    v = np.linspace(-1.5, 1.5, 3001)
    f = tsa.force(v)
    assert np.all(f * v <= 0)  # dissipative
    assert np.max(np.abs(np.diff(f))) < 3000 * 0.001 + 1e-9  # continuous at the knees
    slope_low = (tsa.force(0.1) - tsa.force(0.05)) / 0.05
    slope_high = (tsa.force(0.6) - tsa.force(0.3)) / 0.3
    assert abs(slope_high) < abs(slope_low)  # digressive
    equivalent = (tsa.force(-0.5) - tsa.force(0.5)) / 1.0
    assert equivalent == pytest.approx(278.0 + 834.0, rel=1e-14)  # the docstring's 834 + 278 N
    assert 1000 < equivalent < 1500  # inside the reference quarter cars' range


@pytest.mark.parametrize(
    ("field", "value"),
    [("rebound_n_s_per_m", 0.0), ("compression_knee_m_s", -0.1), ("blowoff", 1.0)],
)
def test_bad_hydraulic_parameters(field, value):
    with pytest.raises(ValidationError, match=field):
        HydraulicDamper(**{field: value})
