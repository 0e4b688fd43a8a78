"""Gymnasium environments shipped with sb3_robust (registered on ``import sb3_robust``)."""

from gymnasium.envs.registration import register, registry


def register_envs() -> None:
    """Register the sb3_robust environments with Gymnasium (idempotent)."""
    if "DoubleIntegrator-v0" not in registry:
        register(
            id="DoubleIntegrator-v0",
            entry_point="sb3_robust.envs.double_integrator:DoubleIntegratorEnv",
            max_episode_steps=200,
        )


__all__ = ["register_envs"]
