"""Gymnasium layer: ``QuarterCarRSA-v0``, its native vector env, specs and registration."""

from __future__ import annotations

ENV_ID = "regen_suspension/QuarterCarRSA-v0"


def register_envs() -> None:
    """Register the environments with Gymnasium (done on ``import regen_suspension`` when
    Gymnasium is installed); idempotent."""
    import gymnasium as gym

    if ENV_ID in gym.registry:
        return
    gym.register(
        id=ENV_ID,
        entry_point="regen_suspension.envs.env:QuarterCarRSAEnv",
        vector_entry_point="regen_suspension.envs.vector_env:QuarterCarRSAVectorEnv",
    )


__all__ = ["ENV_ID", "register_envs"]
