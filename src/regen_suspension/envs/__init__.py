"""Gymnasium layer: ``QuarterCarRSA-v0`` and ``-v1``, their native vector env, specs and
registration."""

from __future__ import annotations

ENV_ID = "regen_suspension/QuarterCarRSA-v0"
#: v1: the v1 RSA on its corner, a logarithmic action map and re-weighted energy (its spec
#: ``envs/quarter_car_rsa_v1.yaml``); v0 stays as it was (a change of results bumps the version).
ENV_ID_V1 = "regen_suspension/QuarterCarRSA-v1"
#: Each id's default spec (a ``config=`` given to ``gym.make`` replaces it).
DEFAULT_SPECS = {ENV_ID: "quarter_car_rsa_v0", ENV_ID_V1: "quarter_car_rsa_v1"}
#: The reward terms as a vector (MO-Gymnasium's convention: ``mo-`` ids, a ``reward_space``).
MO_ENV_ID_V1 = "regen_suspension/mo-QuarterCarRSA-v1"


def register_envs() -> None:
    """Register the environments with Gymnasium (done on ``import regen_suspension`` when
    Gymnasium is installed); idempotent."""
    import gymnasium as gym

    for env_id, spec in DEFAULT_SPECS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="regen_suspension.envs.env:QuarterCarRSAEnv",
            vector_entry_point="regen_suspension.envs.vector_env:QuarterCarRSAVectorEnv",
            kwargs={"config": spec},
        )
    if MO_ENV_ID_V1 not in gym.registry:
        gym.register(
            id=MO_ENV_ID_V1,
            entry_point="regen_suspension.envs.multi_objective:QuarterCarRSAMultiObjectiveEnv",
            kwargs={"config": DEFAULT_SPECS[ENV_ID_V1]},
            disable_env_checker=True,  # its checker wants a scalar reward (as MO-Gymnasium's)
        )


__all__ = ["DEFAULT_SPECS", "ENV_ID", "ENV_ID_V1", "MO_ENV_ID_V1", "register_envs"]
