"""
Action mixing of the action-robust MDPs (Tessler, Efroni & Mannor, 2019) and their critic targets.

PR-MDP (``"probabilistic"``): with probability 1 − α the actor's action is played, otherwise the adversary's.
NR-MDP (``"noisy"``): the played action is the convex combination (1 − α)·a + α·ā.
"""

from collections.abc import Callable

import numpy as np
import torch as th
from stable_baselines3.common.policies import ContinuousCritic

MIXTURES = ("probabilistic", "noisy")


def mix_behaviour_actions(
    actor_action: np.ndarray,
    adversary_action: Callable[[], np.ndarray],
    alpha: float,
    mixture: str,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """
    The joint behaviour policy π_mix(μ, μ̄) on a batch of actions (one row per env).

    :param actor_action: the actor's (noisy, clipped) actions, shape (n_envs, action_dim)
    :param adversary_action: returns the adversary's actions, shape (n_envs, action_dim); called only when
        needed (PR-MDP: only on steps where the adversary plays in some env, so most steps skip its forward pass)
    :param alpha: α, the adversary's probability (PR) or weight (NR)
    :param mixture: ``"probabilistic"`` or ``"noisy"``
    :param rng: generator for the PR coin flips (one per env)
    :return: the played actions and a boolean mask of the rows where the adversary played (PR; all False for NR)
    """
    if mixture == "probabilistic":
        # PR-MDP: one Bernoulli(α) draw per env, shape (n_envs,)
        adversary_plays = rng.random(len(actor_action)) < alpha
        if not adversary_plays.any():
            return actor_action, adversary_plays
        return np.where(adversary_plays[:, None], adversary_action(), actor_action), adversary_plays
    # NR-MDP: (1 − α)·a + α·ā
    played = (1.0 - alpha) * actor_action + alpha * adversary_action()
    return played, np.zeros(actor_action.shape[0], dtype=bool)


def robust_next_q(
    critic_target: ContinuousCritic,
    next_observations: th.Tensor,
    next_actor_actions: th.Tensor,
    next_adversary_actions: th.Tensor,
    alpha: float,
    mixture: str,
) -> th.Tensor:
    """
    Value of the next state under the joint target policy, before the min over critics.

    PR: (1 − α)·Q′(s′, μ′(s′)) + α·Q′(s′, μ̄′(s′)) — the exact expectation over the mixture, not a sample.
    Both critic evaluations run as one forward pass on the stacked (2B) batch.
    NR: Q′(s′, (1 − α)·μ′(s′) + α·μ̄′(s′)).

    :param critic_target: the target critic Q′ (with one or more Q-networks)
    :param next_observations: s′, shape (B, obs_dim) (or a dict of such tensors)
    :param next_actor_actions: μ′(s′), shape (B, action_dim)
    :param next_adversary_actions: μ̄′(s′), shape (B, action_dim)
    :param alpha: α
    :param mixture: ``"probabilistic"`` or ``"noisy"``
    :return: next Q-values, shape (B, n_critics)
    """
    if mixture == "probabilistic":
        batch_size = next_actor_actions.shape[0]
        if isinstance(next_observations, dict):
            stacked_obs = {key: th.cat([obs, obs], dim=0) for key, obs in next_observations.items()}
        else:
            stacked_obs = th.cat([next_observations, next_observations], dim=0)  # (2B, obs_dim)
        stacked_actions = th.cat([next_actor_actions, next_adversary_actions], dim=0)  # (2B, action_dim)
        q_values = th.cat(critic_target(stacked_obs, stacked_actions), dim=1)  # (2B, n_critics)
        q_actor, q_adversary = q_values[:batch_size], q_values[batch_size:]  # (B, n_critics) each
        return (1.0 - alpha) * q_actor + alpha * q_adversary
    mixed = (1.0 - alpha) * next_actor_actions + alpha * next_adversary_actions
    return th.cat(critic_target(next_observations, mixed), dim=1)
