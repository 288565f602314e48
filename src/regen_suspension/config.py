"""Base class for every parameter model: validated, frozen, unknown keys rejected.

Derived quantities are properties (never stored fields), so they cannot drift from the inputs.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class FrozenModel(BaseModel):
    """Immutable, strictly validated parameter set. Field units are in the field names."""

    model_config = ConfigDict(
        frozen=True,
        extra="forbid",
        validate_default=True,
        allow_inf_nan=False,
    )
