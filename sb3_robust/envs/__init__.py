"""
Gymnasium environments shipped with sb3_robust (registered on ``import sb3_robust``).

Layers: the environments are the lower layer; they never import :mod:`sb3_robust.wrappers` (the wrappers import
them). The parameter-randomised ids are registered here by entry-point string, their factories live in
:mod:`sb3_robust.wrappers.randomized`.
"""

from gymnasium.envs.registration import register, registry

from sb3_robust.envs.fetch import register_fetch_envs
from sb3_robust.envs.route_choice import register_route_choice

#: The Random Barrier world's ids → their constructor kwargs
RANDOM_BARRIER_IDS: dict[str, dict[str, bool]] = {
    "sb3_robust/RandomBarrier-v0": {},
    "sb3_robust/RandomBarrierContinuous-v0": {"continuous": True},
}

#: Parameter-randomised envs (:mod:`sb3_robust.wrappers.randomized`) → (entry point, time limit, reward threshold)
RANDOMIZED_IDS: dict[str, tuple[str, int, float | None]] = {
    "sb3_robust/RandomizedCartPole-v1": ("sb3_robust.wrappers.randomized:randomized_cartpole", 500, 475.0),
    "sb3_robust/RandomizedRandomBarrier-v0": ("sb3_robust.wrappers.randomized:randomized_random_barrier", 100, None),
}


def register_envs() -> None:
    """
    Register the sb3_robust environments with Gymnasium (idempotent).

    ``DoubleIntegrator-v0``; ``sb3_robust/RandomBarrier-v0`` and ``sb3_robust/RandomBarrierContinuous-v0`` (the
    Random Barrier world, :class:`~sb3_robust.envs.random_barrier.RandomBarrierEnv`, with discrete and continuous
    actions, 100-step time limit); ``sb3_robust/RouteChoice-v0`` (the world reduced to its route decision,
    :class:`~sb3_robust.envs.route_choice.RouteChoiceEnv`); ``sb3_robust/RandomizedCartPole-v1`` and
    ``sb3_robust/RandomizedRandomBarrier-v0`` (CartPole's pole mass and length, the Random Barrier's wall
    probability drawn anew per episode, :mod:`sb3_robust.wrappers.randomized`); and, when gymnasium-robotics is
    installed, ``FetchReach-v4``, ``FetchPush-v4``, ``FetchSlide-v4`` and ``FetchPickAndPlace-v4`` re-registered
    through our entry points, which make them work under mujoco >= 3.12 (see
    :func:`~sb3_robust.envs.fetch.register_fetch_envs`).
    """
    if "DoubleIntegrator-v0" not in registry:
        register(
            id="DoubleIntegrator-v0",
            entry_point="sb3_robust.envs.double_integrator:DoubleIntegratorEnv",
            max_episode_steps=200,
        )
    for env_id, (entry_point, steps, threshold) in RANDOMIZED_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point, max_episode_steps=steps, reward_threshold=threshold)
    for env_id, kwargs in RANDOM_BARRIER_IDS.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="sb3_robust.envs.random_barrier:RandomBarrierEnv",
                max_episode_steps=100,
                kwargs=dict(kwargs),
            )
    register_route_choice()
    register_fetch_envs()


__all__ = ["RANDOMIZED_IDS", "RANDOM_BARRIER_IDS", "register_envs"]
