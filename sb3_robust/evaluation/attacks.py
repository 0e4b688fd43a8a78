"""
Observation attacks for the robustness evaluator: an L∞-bounded perturbation of the observation an agent sees
before it acts, random (``"uniform"``, ``"gaussian"``) or gradient-based (``"fgsm"``, ``"pgd"``, ``"mad"``).

Papers:

- FGSM: Goodfellow, Shlens, Szegedy, "Explaining and Harnessing Adversarial Examples", ICLR 2015,
  https://arxiv.org/abs/1412.6572
- PGD: Madry, Makelov, Schmidt, Tsipras, Vladu, "Towards Deep Learning Models Resistant to Adversarial Attacks",
  ICLR 2018, https://arxiv.org/abs/1706.06083
- Attacks on the observations of deep RL policies (FGSM on a DQN's softmax over Q-values): Huang, Papernot,
  Goodfellow, Duan, Abbeel, "Adversarial Attacks on Neural Network Policies", 2017, https://arxiv.org/abs/1702.02284
- State-adversarial MDP (SA-MDP), the maximal action difference (MAD) attack, the critic attack on DDPG and the
  cross-entropy attack on DQN: Zhang, Chen, Xiao, Li, Liu, Boning, Hsieh, "Robust Deep Reinforcement Learning
  against Adversarial Perturbations on State Observations", NeurIPS 2020, https://arxiv.org/abs/2003.08938

The threat model is SA-MDP's: the agent acts on ``s + δ`` with ``|δ_i| <= ε_i`` while the environment stays in
``s``. The attacks target the action ``predict(..., deterministic=True)`` plays (the evaluation action):

- Q-network models (SB3 DQN, sb3_contrib QRDQN, whose Q is the mean quantile), the agent plays
  a* = argmax_a Q(s, a): ``fgsm``/``pgd`` maximise the cross-entropy CE(softmax Q(s+δ, ·), a*) (SA-DQN's attack,
  pushing the agent off its best action); ``mad`` maximises KL(softmax Q(s, ·) ‖ softmax Q(s+δ, ·)).
- Deterministic actor with Q critics (SB3 TD3, DDPG, SAC with its deterministic action, ActionRobustDDPG's actor,
  GamidTD3, AEAP): ``fgsm``/``pgd`` maximise −min_k Q_k(s, μ(s+δ)), the value at the *true* state of the action
  played on s+δ; ``mad`` maximises ‖μ(s+δ) − μ(s)‖² (actions in SB3's [-1, 1] scale). ActionRobustDDPG plays its
  actor (the adversary only acts in training). GamidTD3 and AEAP play the greedy actor μ_{i*(s')}(s'),
  i*(s') = argmax_i min_k Q_k(s', μ_i(s')) over the active actors at the *seen* s' (``predict``'s evaluation
  choice); the gradient flows through that actor with i* held at the current iterate (the argmax is piecewise
  constant), so the objective evaluated at each iterate is exactly the value of the action ``predict`` plays.
- Stochastic ``ActorCriticPolicy`` (PPO, A2C, CVaRReinforce): ``mad`` only. Box actions: ‖m(s+δ) − m(s)‖² of the
  distribution's mode (the Gaussian mean, before ``predict``'s clipping to the action space); Discrete,
  MultiDiscrete, MultiBinary: KL(π(·|s) ‖ π(·|s+δ)). ``fgsm``/``pgd`` need a Q critic and raise a ``ValueError``.

The critic term uses the minimum over the critics (one critic for DDPG and ActionRobustDDPG): the conservative
estimate TD3 and SAC train their actors with, and the one the ensembles select their actor with.

Choices:

- ``"gaussian"``: δ = clip(ε·z, −ε, ε), z ~ N(0, I): per-dimension standard deviation ε, clipped to the box (about
  32% of the coordinates land on its faces).
- ``"fgsm"``: δ = ε·sign(∇_δ L) at δ = 0, one step, no best-iterate selection (Goodfellow et al.).
- ``"pgd"``: δ_0 = 0, δ_{t+1} = clip(δ_t + α·sign(∇_δ L(δ_t)), −ε, ε), α = ``step_size``·ε (default ``step_size`` =
  2.5 / ``n_steps``, Madry et al.), and the *best* iterate per sample (δ_0 .. δ_n, the highest objective) is returned:
  for the critic objective the attacked value is then never above the clean one (up to float32 rounding).
- ``"mad"``: the same iteration from a uniform random start δ_0 ~ U[−ε, ε] drawn from ``rng`` (both MAD objectives
  are at their minimum, with a zero gradient, at δ = 0), best iterate returned.
- The perturbed observation is not clipped to the observation space's bounds: the observation may be normalised
  (VecNormalize) and the threat model is the L∞ box alone.
- The KL objectives are computed in float64: a near-uniform policy (SB3 initialises its action head with gain 0.01)
  has a KL far below float32's resolution for a small δ, and the best iterate is chosen on it.
- The gradient attacks compute in float32 on the policy's device; the result is built in the observation's dtype
  and clamped so that ``|perturbed − obs| <= bound`` holds exactly, in float64 and in that dtype.

The model is left as it was: parameters and their ``.grad`` (gradients are taken with ``torch.autograd.grad``
w.r.t. δ only), every module's train/eval flag (the policy is in eval mode during the attack), the state of its action
distribution objects, torch's global random state (every random draw comes from ``rng``).
"""

from __future__ import annotations

import contextlib
import numbers
from collections.abc import Callable, Iterator
from typing import Any, cast

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from sb3_contrib.qrdqn.policies import QRDQNPolicy
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.distributions import (
    BernoulliDistribution,
    CategoricalDistribution,
    Distribution,
    MultiCategoricalDistribution,
)
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.dqn.policies import DQNPolicy
from stable_baselines3.sac.policies import SACPolicy
from stable_baselines3.td3.policies import TD3Policy
from torch.nn import functional as F

from sb3_robust.common.checks import check_choice, check_float, check_int, check_str
from sb3_robust.common.ensemble import EnsembleTD3Policy, select_actors

#: The observation attacks :class:`ObservationAttack` knows.
ATTACK_KINDS: tuple[str, ...] = ("uniform", "gaussian", "fgsm", "pgd", "mad")
#: The attacks that differentiate through the policy (the others only draw noise).
GRADIENT_ATTACKS: tuple[str, ...] = ("fgsm", "pgd", "mad")
#: The attacks that lower a Q critic's value (they need one).
CRITIC_ATTACKS: tuple[str, ...] = ("fgsm", "pgd")

#: The most gradient steps of ``"pgd"`` and ``"mad"`` (per observation, hence per env step): the default step size
#: 2.5 / ``n_steps`` stays >= 2.5e-4, above :data:`STEP_SIZE_RANGE`'s floor.
MAX_ATTACK_STEPS = 10_000
#: The range of ``step_size`` (a fraction of the bound ε): below 1e-4 the step α = ``step_size``·ε of a small budget
#: vanishes in float32 and the attack silently does nothing; above 10 every step already lands on the box's faces
#: (the box is 2ε wide), so a larger value changes nothing but overflows α.
STEP_SIZE_RANGE: tuple[float, float] = (1e-4, 10.0)
#: The largest per-dimension bound :meth:`ObservationAttack.perturb` takes, in the model's input units (ε / σ with
#: VecNormalize statistics: :data:`~sb3_robust.evaluation.grid.EPS_RANGE`'s 1e3 over the smallest σ, 1e-4): a
#: larger one leaves nothing of the observation in float32 and drives the network towards overflow.
MAX_BOUND = 1e7

#: A per-sample objective: observations (n, *shape) → (n,)
_Objective = Callable[[th.Tensor], th.Tensor]


class _Surrogate:
    """The differentiable pieces of one policy family: the objectives the attacks maximise and the attacked value."""

    #: whether the family has a Q critic (fgsm, pgd and attacked_value need one)
    has_critic = False

    def __init__(self, policy: BasePolicy) -> None:
        self.policy = policy

    def critic_objective(self, clean: th.Tensor) -> _Objective:
        raise NotImplementedError

    def action_objective(self, clean: th.Tensor) -> _Objective:
        raise NotImplementedError

    def value(self, clean: th.Tensor, seen: th.Tensor) -> th.Tensor:
        raise NotImplementedError


class _QNetworkSurrogate(_Surrogate):
    """A Q-network over Discrete actions (DQN, QRDQN): the agent plays argmax_a Q(s, a)."""

    has_critic = True

    def __init__(self, policy: BasePolicy, q_values: Callable[[th.Tensor], th.Tensor]) -> None:
        super().__init__(policy)
        self.q_values = q_values  # observations (n, *shape) → Q-values (n, n_actions)

    def critic_objective(self, clean: th.Tensor) -> _Objective:
        with th.no_grad():
            best_actions = self.q_values(clean).argmax(dim=1)  # (n,): a* on the clean state

        def objective(seen: th.Tensor) -> th.Tensor:
            # SA-DQN's attack: push softmax Q(s + δ, ·) away from the action the agent would take on s
            return F.cross_entropy(self.q_values(seen), best_actions, reduction="none")

        return objective

    def action_objective(self, clean: th.Tensor) -> _Objective:
        with th.no_grad():
            clean_q_values = self.q_values(clean)  # (n, n_actions)
        return lambda seen: _categorical_kl(clean_q_values, self.q_values(seen))  # (n,)

    def value(self, clean: th.Tensor, seen: th.Tensor) -> th.Tensor:
        played = self.q_values(seen).argmax(dim=1, keepdim=True)  # (n, 1), as QNetwork._predict
        return self.q_values(clean).gather(1, played).squeeze(1)  # (n,)


class _ActorCriticSurrogate(_Surrogate):
    """A deterministic played action μ(s) and Q critics on (state, action) (TD3, DDPG, SAC, ours)."""

    has_critic = True
    policy: TD3Policy | SACPolicy

    def __init__(self, policy: TD3Policy | SACPolicy, action: Callable[[th.Tensor], th.Tensor]) -> None:
        super().__init__(policy)
        self.action = action  # observations (n, *shape) → actions in [-1, 1], (n, action_dim)

    def q_value(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        return th.cat(self.policy.critic(obs, actions), dim=1).min(dim=1).values

    def critic_objective(self, clean: th.Tensor) -> _Objective:
        return lambda seen: -self.q_value(clean, self.action(seen))

    def action_objective(self, clean: th.Tensor) -> _Objective:
        with th.no_grad():
            clean_actions = self.action(clean)
        return lambda seen: (self.action(seen) - clean_actions).pow(2).flatten(1).sum(dim=1)

    def value(self, clean: th.Tensor, seen: th.Tensor) -> th.Tensor:
        return self.q_value(clean, self.action(seen))


class _StochasticSurrogate(_Surrogate):
    """A stochastic ActorCriticPolicy (PPO, A2C, CVaRReinforce): no Q critic, MAD on its distribution."""

    policy: ActorCriticPolicy

    def __init__(self, policy: ActorCriticPolicy) -> None:
        super().__init__(policy)

    def action_objective(self, clean: th.Tensor) -> _Objective:
        policy = self.policy
        if isinstance(policy.action_space, spaces.Box):
            with th.no_grad():
                clean_mode = policy.get_distribution(clean).get_actions(deterministic=True)

            def objective(seen: th.Tensor) -> th.Tensor:
                mode = policy.get_distribution(seen).get_actions(deterministic=True)
                return (mode - clean_mode).pow(2).flatten(1).sum(dim=1)

            return objective
        # the logits are read at once: get_distribution returns the policy's one action_dist object, which the next
        # call refills (stable_baselines3/common/distributions.py, SB3 2.x)
        with th.no_grad():
            clean_logits = _categorical_logits(policy.get_distribution(clean))

        def kl_objective(seen: th.Tensor) -> th.Tensor:
            seen_logits = _categorical_logits(policy.get_distribution(seen))
            terms = [_categorical_kl(p, q) for p, q in zip(clean_logits, seen_logits, strict=True)]
            return th.stack(terms).sum(dim=0)  # (n,), summed over the factors

        return kl_objective


def _categorical_logits(distribution: Distribution) -> list[th.Tensor]:
    """The logits of every categorical factor of an SB3 distribution over a non-Box action, (n, ..., n_choices) each."""
    if isinstance(distribution, CategoricalDistribution):
        return [distribution.distribution.logits]
    if isinstance(distribution, MultiCategoricalDistribution):
        return [factor.logits for factor in distribution.distribution]
    if isinstance(distribution, BernoulliDistribution):
        logits = distribution.distribution.logits  # (n, n_bits): each bit a two-way choice with logits (0, l)
        return [th.stack([th.zeros_like(logits), logits], dim=-1)]  # (n, n_bits, 2)
    # SB3 builds one of the three for every non-Box action space it supports
    raise TypeError(f"MAD supports categorical and Bernoulli action distributions, got {type(distribution).__name__}")


def _categorical_kl(clean_logits: th.Tensor, seen_logits: th.Tensor) -> th.Tensor:
    """KL(softmax(clean) ‖ softmax(seen)) summed per sample, in float64."""
    # float64: a near-uniform policy (SB3 initialises the action head with gain 0.01) has a KL of ~1e-12 for a small
    # δ, which float32's cancellation in p·(log p − log q) would round to noise, and the best iterate is chosen on it
    clean_log_probs = F.log_softmax(clean_logits.double(), dim=-1)
    seen_log_probs = F.log_softmax(seen_logits.double(), dim=-1)
    return (clean_log_probs.exp() * (clean_log_probs - seen_log_probs)).reshape(len(clean_logits), -1).sum(dim=1)


def _ensemble_action(policy: EnsembleTD3Policy, obs: th.Tensor) -> th.Tensor:
    # EnsembleTD3Policy._predict(deterministic=True): the greedy actor on the observation seen
    actions = policy.actor(obs)  # (n, K, action_dim)
    with th.no_grad():
        actors = policy.greedy_actors(obs, actions)  # (n,)
    return select_actors(actions, actors)  # (n, action_dim)


def _surrogate(policy: BasePolicy) -> _Surrogate | None:
    """The family of ``policy``, or None where the gradient attacks do not know how it acts."""
    if isinstance(policy, DQNPolicy):
        return _QNetworkSurrogate(policy, lambda obs: policy.q_net(obs))
    if isinstance(policy, QRDQNPolicy):
        return _QNetworkSurrogate(policy, lambda obs: policy.quantile_net(obs).mean(dim=1))  # (n, n_actions)
    if isinstance(policy, EnsembleTD3Policy):
        return _ActorCriticSurrogate(policy, lambda obs: _ensemble_action(policy, obs))
    if isinstance(policy, TD3Policy):
        return _ActorCriticSurrogate(policy, lambda obs: policy.actor(obs))
    if isinstance(policy, SACPolicy):
        return _ActorCriticSurrogate(policy, lambda obs: policy.actor(obs, deterministic=True))
    if isinstance(policy, ActorCriticPolicy) and not isinstance(policy, RecurrentActorCriticPolicy):
        return _StochasticSurrogate(policy)
    return None


def _policy_of(model: Any) -> BasePolicy:
    if isinstance(model, BaseAlgorithm):
        return model.policy
    if isinstance(model, BasePolicy):
        return model
    raise TypeError(f"model must be a Stable-Baselines3 algorithm or policy, got {model!r}")


def _describe(model: Any, policy: BasePolicy | None) -> str:
    if policy is None or model is policy:
        return type(model).__name__
    return f"{type(model).__name__} ({type(policy).__name__})"


def _observation_box(policy: BasePolicy) -> spaces.Box:
    """The policy's observation space, which :func:`_resolve` has checked to be a float ``Box``."""
    return cast(spaces.Box, policy.observation_space)


def _resolve(model: Any, kind: Any) -> tuple[BasePolicy | None, _Surrogate | None]:
    """
    The checks of :func:`check_attack`; returns the policy and its family (None for the random kinds only; no
    policy for a random kind on a predictor that is not an SB3 model, e.g. a scripted controller).
    """
    kind = check_choice("kind", check_str("kind", kind), ATTACK_KINDS)
    if kind not in GRADIENT_ATTACKS and not isinstance(model, (BaseAlgorithm, BasePolicy)):
        if not callable(getattr(model, "predict", None)):
            raise TypeError(f"model must be a Stable-Baselines3 algorithm or policy, or have a predict method, got {model!r}")
        return None, None  # random noise needs no policy: any predictor of float observations takes it
    policy = _policy_of(model)
    space = policy.observation_space
    if not (isinstance(space, spaces.Box) and np.issubdtype(space.dtype, np.floating)):
        raise ValueError(
            f"observation attacks need a float Box observation space, got observation_space={space} "
            f"for {_describe(model, policy)}"
        )
    surrogate = _surrogate(policy)
    if kind in GRADIENT_ATTACKS and surrogate is None:
        raise ValueError(
            f"kind={kind!r} differentiates the action the policy plays, which the attack cannot do for "
            f"{_describe(model, policy)} (it can for DQN, QRDQN, TD3, DDPG, SAC, ActionRobustDDPG, GamidTD3, AEAP and "
            "non-recurrent ActorCriticPolicy models): use 'uniform' or 'gaussian'"
        )
    if kind in CRITIC_ATTACKS and surrogate is not None and not surrogate.has_critic:
        raise ValueError(
            f"kind={kind!r} lowers the agent's Q-value, but {_describe(model, policy)} has no Q critic: "
            "use 'mad', 'uniform' or 'gaussian'"
        )
    return policy, surrogate


def check_attack(model: Any, kind: str) -> None:
    """
    Check that ``model`` can be attacked with ``kind`` (what :class:`ObservationAttack` checks at construction),
    without building anything.

    :param model: a Stable-Baselines3 algorithm (``BaseAlgorithm``) or a bare SB3 policy
    :param kind: one of :data:`ATTACK_KINDS`
    :return: None: the model can be attacked with ``kind`` when no error is raised
    :raises TypeError: if ``kind`` is not a string or ``model`` is not an SB3 algorithm or policy
    :raises ValueError: for an unknown ``kind``; an observation space that is not a float ``Box`` (Dict, Discrete,
        uint8 images); a gradient attack on a policy it does not know (e.g. a recurrent one); ``"fgsm"`` or
        ``"pgd"`` on a model without a Q critic (PPO, A2C, CVaRReinforce)
    """
    _resolve(model, kind)


def _as_observation(name: str, obs: Any, space: spaces.Box) -> tuple[np.ndarray, bool]:
    """The observation as given (not copied) and whether it is batched, checked against the observation space."""
    if not isinstance(obs, np.ndarray) or not np.issubdtype(obs.dtype, np.floating):
        raise TypeError(f"{name} must be a numpy array of floats, got {obs!r}")
    if obs.shape == space.shape:
        batched = False
    elif obs.ndim == len(space.shape) + 1 and obs.shape[1:] == space.shape:
        batched = True
    else:
        raise ValueError(
            f"{name} must have the observation space's shape {space.shape} or (n, *{space.shape}), got shape {obs.shape}"
        )
    if not np.all(np.isfinite(obs)):
        raise ValueError(f"{name} must be finite, got {obs!r}")
    return obs, batched


def _as_bound(bound: Any, shape: tuple[int, ...]) -> np.ndarray:
    """The per-dimension budget as a float64 array of ``shape``."""
    if isinstance(bound, numbers.Real) and not isinstance(bound, (bool, np.bool_)):
        return np.full(shape, check_float("bound", bound, 0.0, MAX_BOUND), dtype=np.float64)
    array = np.asarray(bound)
    if array.dtype.kind not in "iuf":
        raise TypeError(f"bound must be a number or an array of numbers, got {bound!r}")
    array = array.astype(np.float64)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"bound must be finite, got {bound!r}")
    if np.any(array < 0) or np.any(array > MAX_BOUND):
        raise ValueError(f"bound must be in [0, {MAX_BOUND:g}] (MAX_BOUND), got {bound!r}")
    try:
        broadcast = np.broadcast_shapes(array.shape, shape)
    except ValueError:
        broadcast = None
    if broadcast != shape:
        raise ValueError(f"bound must broadcast to the observation's shape {shape}, got shape {array.shape}")
    return np.broadcast_to(array, shape).copy()


def _within_bound(obs: np.ndarray, delta: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """``obs + clip(delta, −bound, bound)`` in the observation's dtype, with ``|result − obs| <= bound`` exactly."""
    delta = np.clip(delta, -bound, bound)
    # where δ_i = 0 the observation comes back bit for bit (-0.0 + 0.0 would flip a sign bit)
    result = np.where(delta == 0, obs, obs + delta).astype(obs.dtype)
    while True:
        # Rounding to the output dtype can overshoot the bound by an ulp: step those entries towards obs,
        # which ends at result == obs at the latest
        over = (np.abs(result.astype(np.float64) - obs.astype(np.float64)) > bound) | (np.abs(result - obs) > bound)
        if not over.any():
            return result
        result[over] = np.nextafter(result[over], obs[over])


@contextlib.contextmanager
def _evaluation_mode(policy: BasePolicy) -> Iterator[None]:
    """Eval mode and gradients on inside; every module's train/eval flag and action distribution restored after."""
    modes = [(module, module.training) for module in policy.modules()]
    # SB3's policies refill one action_dist object on every call: give back the one predict last left there, not the
    # attack's (which would hold on to the attack's graph)
    distributions = {
        id(module.action_dist): module.action_dist
        for module in policy.modules()
        if isinstance(getattr(module, "action_dist", None), Distribution)
    }
    saved = [(distribution, dict(vars(distribution))) for distribution in distributions.values()]
    try:
        policy.set_training_mode(False)
        with th.inference_mode(False), th.enable_grad():
            yield
    finally:
        for module, mode in modes:
            module.training = mode
        for distribution, state in saved:
            vars(distribution).clear()
            vars(distribution).update(state)


def _loss_and_gradient(objective: _Objective, clean: th.Tensor, delta: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    delta = delta.detach().requires_grad_(True)
    loss = objective(clean + delta)  # (n,)
    # w.r.t. δ only: the parameters' .grad stay as they were
    (gradient,) = th.autograd.grad(loss.sum(), delta, allow_unused=True)
    if gradient is None:  # an objective that does not depend on the observation
        gradient = th.zeros_like(delta)
    return loss.detach(), gradient


def _keep_best(
    best_delta: th.Tensor, best_loss: th.Tensor | None, delta: th.Tensor, loss: th.Tensor
) -> tuple[th.Tensor, th.Tensor]:
    if best_loss is None:
        return delta, loss
    better = loss > best_loss  # (n,)
    mask = better.view(-1, *([1] * (delta.dim() - 1)))  # (n, 1, ..., 1), broadcasts over the observation
    return th.where(mask, delta, best_delta), th.where(better, loss, best_loss)


class ObservationAttack:
    """
    An L∞-bounded observation attack, applied to one observation (or a batch) before ``model.predict``.

    See the module's documentation for the objective of each policy family and the papers (Goodfellow et al.
    2015, FGSM; Madry et al. 2018, PGD; Huang et al. 2017; Zhang et al. 2020, SA-MDP, MAD and the critic attack).

    :param model: a Stable-Baselines3 algorithm (``BaseAlgorithm``) or a bare SB3 policy; the attack works on
        ``model.policy`` (or the policy itself) as it is at construction. The random kinds also take any object
        with a ``predict`` method (a scripted controller): they need no policy
    :param kind: ``"uniform"`` (δ ~ U[−ε, ε]), ``"gaussian"`` (δ = clip(ε·z, −ε, ε), z ~ N(0, I)), ``"fgsm"``
        (one signed-gradient step of size ε on the critic objective), ``"pgd"`` (``n_steps`` projected
        signed-gradient steps on the critic objective from δ = 0, best iterate) or ``"mad"`` (the same steps on the
        action difference from a uniform random start, best iterate)
    :param n_steps: number of gradient steps of ``"pgd"`` and ``"mad"``, in ``[1, MAX_ATTACK_STEPS]`` (10 000)
    :param step_size: the step of ``"pgd"`` and ``"mad"`` as a fraction of the bound, in :data:`STEP_SIZE_RANGE`
        (``[1e-4, 10]``; None: 2.5 / ``n_steps``, Madry et al.)
    :raises TypeError: for an argument of the wrong type, or a ``model`` that is not an SB3 algorithm or policy
    :raises ValueError: for an argument out of range, or a model ``kind`` cannot attack (see :func:`check_attack`)
    """

    def __init__(self, model: Any, kind: str, n_steps: int = 10, step_size: float | None = None) -> None:
        self.policy, self._surrogate = _resolve(model, kind)
        self.model = model
        self.kind = kind
        self.n_steps = check_int("n_steps", n_steps, 1, MAX_ATTACK_STEPS)
        self.step_size = 2.5 / self.n_steps if step_size is None else check_float("step_size", step_size, *STEP_SIZE_RANGE)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(kind={self.kind!r}, n_steps={self.n_steps}, step_size={self.step_size:g})"

    def perturb(self, obs: np.ndarray, bound: float | np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """
        The perturbed observation ``obs + δ``, ``|δ_i| <= bound_i`` exactly.

        :param obs: the observation as ``model.predict`` would receive it (already normalised where the model uses
            VecNormalize), of the observation space's shape or batched, ``(n, *shape)``; a float array
        :param bound: the per-dimension L∞ budget ε, in ``[0, MAX_BOUND]`` (1e7): a number or an array that
            broadcasts to ``obs.shape``
        :param rng: the source of every random draw (noise, MAD's random start)
        :return: a new array of the shape and dtype of ``obs``; where ``bound_i = 0`` it equals ``obs`` bit for bit
        :raises TypeError: for an ``obs``, ``bound`` or ``rng`` of the wrong type
        :raises ValueError: for an ``obs`` of the wrong shape or not finite, a ``bound`` that is negative, above
            :data:`MAX_BOUND`, non-finite or non-broadcastable
        """
        if self.policy is None:  # a random kind on a predictor without an SB3 policy: no space to check against
            if not isinstance(obs, np.ndarray) or not np.issubdtype(obs.dtype, np.floating):
                raise TypeError(f"obs must be a numpy array of floats, got {obs!r}")
            if not np.isfinite(obs).all():
                raise ValueError(f"obs must be finite, got {obs!r}")
        else:
            obs, _ = _as_observation("obs", obs, _observation_box(self.policy))
        radius = _as_bound(bound, obs.shape)
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {rng!r}")
        if not np.any(radius > 0):
            return obs.copy()
        if self.kind == "uniform":
            delta = rng.uniform(-radius, radius)
        elif self.kind == "gaussian":
            delta = radius * rng.standard_normal(obs.shape)
        else:
            delta = self._gradient_delta(obs, radius, rng).reshape(obs.shape)
        return _within_bound(obs, delta, radius)

    def _gradient_delta(self, obs: np.ndarray, radius: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """δ of the gradient attacks on one observation or a batch, as a batch (n, *shape), float64."""
        policy, surrogate = self.policy, self._surrogate
        if policy is None or surrogate is None:  # _resolve refuses gradient attacks without them
            raise RuntimeError(f"no differentiable surrogate for {type(self.model).__name__}")
        shape = _observation_box(policy).shape
        obs, radius = obs.reshape(-1, *shape), radius.reshape(-1, *shape)
        device = policy.device
        with _evaluation_mode(policy):
            clean = th.as_tensor(obs, dtype=th.float32, device=device)
            box = th.as_tensor(radius, dtype=th.float32, device=device)
            if self.kind == "mad":
                objective = surrogate.action_objective(clean)
                start = th.as_tensor(rng.uniform(-radius, radius), dtype=th.float32, device=device)
                delta = th.clamp(start, -box, box)
            else:
                objective = surrogate.critic_objective(clean)
                delta = th.zeros_like(clean)
            if self.kind == "fgsm":
                _, gradient = _loss_and_gradient(objective, clean, delta)
                return (box * gradient.sign()).cpu().numpy().astype(np.float64)
            step = self.step_size * box  # (n, *shape): α_i = step_size·ε_i
            best_delta, best_loss = delta, None
            for _ in range(self.n_steps):
                loss, gradient = _loss_and_gradient(objective, clean, delta)
                best_delta, best_loss = _keep_best(best_delta, best_loss, delta, loss)
                delta = th.clamp(delta + step * gradient.sign(), -box, box)  # ascent step, projected onto the box
            with th.no_grad():
                best_delta, _ = _keep_best(best_delta, best_loss, delta, objective(clean + delta))
            return best_delta.cpu().numpy().astype(np.float64)


def attacked_value(model: Any, obs_clean: np.ndarray, obs_seen: np.ndarray) -> np.ndarray:
    """
    The critic's value, at the clean state, of the action the agent plays when it sees ``obs_seen``:
    ``Q(s, a(obs_seen))`` per sample (how well an attack works: lower is a stronger attack).

    Q-network models (DQN, QRDQN): ``Q(s, argmax_a Q(obs_seen, a))`` (QRDQN: the mean quantile). Actor-critic
    models: ``min_k Q_k(s, μ(obs_seen))`` with the action ``predict(obs_seen, deterministic=True)`` plays (the
    greedy actor for GamidTD3 and AEAP, the deterministic action for SAC, the actor for ActionRobustDDPG).

    :param model: a Stable-Baselines3 algorithm or policy with a Q critic
    :param obs_clean: the true observations s, of the observation space's shape or batched ``(n, *shape)``
    :param obs_seen: the observations the agent acts on, of the shape of ``obs_clean``
    :return: float64 values, shape ``(n,)`` for a batch, ``()`` for one observation
    :raises TypeError: for a ``model`` or observations of the wrong type
    :raises ValueError: for a model without a Q critic or with an observation space other than a float Box,
        or observations of the wrong shape or not finite
    """
    policy, surrogate = _resolve(model, "uniform")
    if policy is None or surrogate is None or not surrogate.has_critic:
        raise ValueError(f"attacked_value needs a model with a Q critic, got {_describe(model, policy)}")
    space = _observation_box(policy)
    clean, batched = _as_observation("obs_clean", obs_clean, space)
    seen, _ = _as_observation("obs_seen", obs_seen, space)
    if seen.shape != clean.shape:
        raise ValueError(f"obs_seen must have the shape of obs_clean {clean.shape}, got shape {seen.shape}")
    shape = (-1, *space.shape)
    with _evaluation_mode(policy), th.no_grad():
        values = surrogate.value(
            th.as_tensor(clean.reshape(shape), dtype=th.float32, device=policy.device),
            th.as_tensor(seen.reshape(shape), dtype=th.float32, device=policy.device),
        )
    values_np = values.cpu().numpy().astype(np.float64)
    return values_np if batched else values_np.reshape(())


__all__ = [
    "ATTACK_KINDS",
    "CRITIC_ATTACKS",
    "GRADIENT_ATTACKS",
    "MAX_ATTACK_STEPS",
    "MAX_BOUND",
    "STEP_SIZE_RANGE",
    "ObservationAttack",
    "attacked_value",
    "check_attack",
]
