"""Gymnasium environments shipped with sb3_robust (registered on ``import sb3_robust``)."""

from gymnasium.envs.registration import register, registry

from sb3_robust.envs.fetch import register_fetch_envs


def register_envs() -> None:
    """
    Register the sb3_robust environments with Gymnasium (idempotent).

    ``DoubleIntegrator-v0``; and, when gymnasium-robotics is installed, ``FetchReach-v4``, ``FetchPush-v4``,
    ``FetchSlide-v4`` and ``FetchPickAndPlace-v4`` re-registered through our entry points, which make them work
    under mujoco >= 3.12 (see :func:`~sb3_robust.envs.fetch.register_fetch_envs`).
    """
    if "DoubleIntegrator-v0" not in registry:
        register(
            id="DoubleIntegrator-v0",
            entry_point="sb3_robust.envs.double_integrator:DoubleIntegratorEnv",
            max_episode_steps=200,
        )
    register_fetch_envs()


__all__ = ["register_envs"]
