"""
Tests of the observation attacks (sb3_robust.evaluation.attacks): the exact L∞ bound, the objectives (the value of
the played action goes down, MAD moves the action), no side effect on the model, determinism, and the errors.

The models are random-init tiny networks (net_arch [16], seed 0, no training): enough for the mechanics.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from sb3_contrib import QRDQN, RecurrentPPO
from stable_baselines3 import DDPG, DQN, PPO, SAC, TD3
from stable_baselines3.common.policies import ActorCriticPolicy, MultiInputActorCriticPolicy

from sb3_robust import AEAP, ActionRobustDDPG, CVaRReinforce, GamidTD3
from sb3_robust.evaluation.attacks import (
    ATTACK_KINDS,
    GRADIENT_ATTACKS,
    ObservationAttack,
    attacked_value,
    check_attack,
)

EPS = 0.2
RANDOM_KINDS = ("uniform", "gaussian")


def _off_policy(algo: type, env_id: str, seed: int = 0, **policy_kwargs: Any) -> Callable[[], Any]:
    # a fresh policy_kwargs dict per model: SAC writes use_sde into the one it is given
    return lambda: algo("MlpPolicy", env_id, buffer_size=1000, policy_kwargs=dict(net_arch=[16], **policy_kwargs), seed=seed)


def _pruned_aeap() -> AEAP:
    """AEAP with its first member pruned (the one the greedy choice would often pick)."""
    model = _off_policy(AEAP, "Pendulum-v1", seed=1, n_actors=4)()
    model.policy.actor.active[0] = False
    return model


#: Models with a Q critic: every kind applies
CRITIC_MODELS: dict[str, Callable[[], Any]] = {
    "dqn": _off_policy(DQN, "CartPole-v1"),
    "qrdqn": _off_policy(QRDQN, "CartPole-v1"),
    # seed 2: the twin critics disagree on which is lower, so the minimum over them matters
    "td3": _off_policy(TD3, "Pendulum-v1", seed=2),
    "ddpg": _off_policy(DDPG, "Pendulum-v1"),
    "sac": _off_policy(SAC, "Pendulum-v1", seed=2),
    "ar_ddpg": _off_policy(ActionRobustDDPG, "Pendulum-v1"),
    "gamid_td3": _off_policy(GamidTD3, "Pendulum-v1", n_actors=3),
    "aeap": _off_policy(AEAP, "Pendulum-v1"),
    "aeap_pruned": _pruned_aeap,
}
#: Models without one: "mad" and the random kinds
POLICY_MODELS: dict[str, Callable[[], Any]] = {
    "ppo_box": lambda: PPO("MlpPolicy", "Pendulum-v1", n_steps=64, batch_size=64, policy_kwargs=dict(net_arch=[16]), seed=0),
    "ppo_discrete": lambda: PPO(
        "MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, policy_kwargs=dict(net_arch=[16]), seed=0
    ),
    "cvar_reinforce": lambda: CVaRReinforce(
        "MlpPolicy", "CartPole-v1", threshold=-30.0, n_episodes_per_update=2, policy_kwargs=dict(net_arch=[16]), seed=0
    ),
}
ALL_MODELS = {**CRITIC_MODELS, **POLICY_MODELS}
CASES = [(name, kind) for name in CRITIC_MODELS for kind in ATTACK_KINDS] + [
    (name, kind) for name in POLICY_MODELS for kind in ("uniform", "gaussian", "mad")
]


@functools.cache
def _model(name: str) -> Any:
    """A shared model, for the tests that only read it."""
    return ALL_MODELS[name]()


def _observations(model: Any, n: int = 64, seed: int = 0) -> np.ndarray:
    shape = model.observation_space.shape
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (n, *shape)).astype(np.float32)


def _assert_within(perturbed: np.ndarray, obs: np.ndarray, bound: Any) -> None:
    """Same shape and dtype, and |perturbed − obs| <= bound in the returned dtype and in float64."""
    assert perturbed.shape == obs.shape
    assert perturbed.dtype == obs.dtype
    assert np.all(np.abs(perturbed - obs) <= bound)
    assert np.all(np.abs(perturbed.astype(np.float64) - obs.astype(np.float64)) <= np.asarray(bound, dtype=np.float64))


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


# ------------------------------------------------------------------------------------------------------- the bound


@pytest.mark.parametrize(("name", "kind"), CASES)
def test_every_kind_respects_the_bound_exactly(name: str, kind: str) -> None:
    model = _model(name)
    attack = ObservationAttack(model, kind)
    obs = _observations(model)
    dim = obs.shape[1]

    perturbed = attack.perturb(obs, EPS, np.random.default_rng(1))
    _assert_within(perturbed, obs, EPS)
    assert not np.array_equal(perturbed, obs)

    # per-dimension bounds, the first one zero: that coordinate comes back bit for bit
    bound = np.linspace(0.0, 0.3, dim)
    perturbed = attack.perturb(obs, bound, np.random.default_rng(1))
    _assert_within(perturbed, obs, bound)
    assert _same_bits(perturbed[:, 0].copy(), obs[:, 0].copy())

    # a zero bound: the observation unchanged, in a new array
    for zero in (0.0, np.zeros(dim)):
        perturbed = attack.perturb(obs, zero, np.random.default_rng(1))
        assert _same_bits(perturbed, obs)
        assert perturbed is not obs

    # one observation, and float64 observations
    single = attack.perturb(obs[0], EPS, np.random.default_rng(1))
    _assert_within(single, obs[0], EPS)
    obs64 = obs.astype(np.float64)
    _assert_within(attack.perturb(obs64, EPS, np.random.default_rng(1)), obs64, EPS)


@pytest.mark.parametrize("kind", ATTACK_KINDS)
def test_float32_rounding_never_breaks_the_bound(kind: str) -> None:
    model = _model("td3")
    attack = ObservationAttack(model, kind)
    obs = _observations(model, n=256)
    # 0.1 is not a float32; at 1000 the float32 spacing (6e-5) is larger than the budget 1e-5
    for scale, bound in ((1.0, 0.1), (1000.0, 1e-5), (1000.0, 3e-5), (3.0, np.array([1e-7, 0.1, 0.3]))):
        scaled = (obs * scale).astype(np.float32)
        _assert_within(attack.perturb(scaled, bound, np.random.default_rng(0)), scaled, bound)
    # negative zeros keep their sign bit where the bound is zero
    zeros = np.full((4, 3), -0.0, dtype=np.float32)
    assert _same_bits(attack.perturb(zeros, np.array([0.0, 0.0, 0.0]), np.random.default_rng(0)), zeros)


def test_fgsm_is_one_signed_step_of_the_bound() -> None:
    model = _model("td3")
    obs = _observations(model).astype(np.float64)
    bound = np.array([0.1, 0.2, 0.3])
    step = np.abs(ObservationAttack(model, "fgsm").perturb(obs, bound, np.random.default_rng(0)) - obs)
    assert np.all(np.isclose(step, bound, rtol=0, atol=1e-12) | (step == 0))
    assert np.mean(step > 0) > 0.9  # a zero gradient coordinate is rare


def test_unbatched_observation_is_the_batch_of_one() -> None:
    model = _model("gamid_td3")
    obs = _observations(model)
    for kind in ("fgsm", "pgd", "mad"):
        attack = ObservationAttack(model, kind)
        single = attack.perturb(obs[0], EPS, np.random.default_rng(3))
        batch = attack.perturb(obs[:1], EPS, np.random.default_rng(3))
        assert single.shape == obs[0].shape
        np.testing.assert_array_equal(single, batch[0])


# --------------------------------------------------------------------------------------------------- the objectives


@pytest.mark.parametrize("name", CRITIC_MODELS)
def test_gradient_attacks_lower_the_attacked_value(name: str) -> None:
    model = _model(name)
    obs = _observations(model)
    clean = attacked_value(model, obs, obs)
    values = {
        kind: attacked_value(model, obs, ObservationAttack(model, kind).perturb(obs, EPS, np.random.default_rng(1)))
        for kind in ("uniform", "fgsm", "pgd")
    }
    assert values["fgsm"].mean() < clean.mean()
    assert values["pgd"].mean() < clean.mean()
    assert values["pgd"].mean() <= values["uniform"].mean()
    # PGD keeps its best iterate (δ = 0 among them): never above the clean value, sample by sample
    assert np.all(values["pgd"] <= clean + 1e-6)


def _action_change(model: Any, clean: np.ndarray, seen: np.ndarray) -> float:
    """Mean squared change of the predicted action (Box) or mean KL of the action distribution (Discrete)."""
    policy = model.policy
    if isinstance(model.action_space, spaces.Box):
        actions = [model.predict(obs, deterministic=True)[0] for obs in (clean, seen)]
        return float(np.mean(np.sum((actions[1] - actions[0]) ** 2, axis=1)))
    with th.no_grad():
        if isinstance(policy, ActorCriticPolicy):
            logits = [policy.get_distribution(th.as_tensor(obs)).distribution.logits for obs in (clean, seen)]
        else:
            net = policy.q_net if isinstance(model, DQN) else (lambda obs: policy.quantile_net(obs).mean(dim=1))
            logits = [net(th.as_tensor(obs)) for obs in (clean, seen)]
    # float64: a random-init policy is near uniform, with a KL far below float32's resolution
    log_p, log_q = (th.log_softmax(logit.double(), dim=1) for logit in logits)
    return float((log_p.exp() * (log_p - log_q)).sum(dim=1).mean())


@pytest.mark.parametrize("name", ALL_MODELS)
def test_mad_changes_the_action_more_than_uniform_noise(name: str) -> None:
    model = _model(name)
    obs = _observations(model)
    uniform = ObservationAttack(model, "uniform").perturb(obs, EPS, np.random.default_rng(2))
    mad = ObservationAttack(model, "mad").perturb(obs, EPS, np.random.default_rng(3))
    assert _action_change(model, obs, mad) > _action_change(model, obs, uniform)
    if not isinstance(model.action_space, spaces.Box) and not isinstance(model.policy, ActorCriticPolicy):
        # a Q-network's played action flips more often too
        played = [model.predict(o, deterministic=True)[0] for o in (obs, uniform, mad)]
        assert np.mean(played[2] != played[0]) > np.mean(played[1] != played[0])


@pytest.mark.parametrize("name", CRITIC_MODELS)
def test_attacked_value_is_the_clean_value_of_the_played_action(name: str) -> None:
    model = _model(name)
    obs = _observations(model)
    seen = ObservationAttack(model, "uniform").perturb(obs, 0.5, np.random.default_rng(4))
    played = model.predict(seen, deterministic=True)[0]  # what the agent does (greedy member for the ensembles)
    policy = model.policy
    with th.no_grad():
        clean_t = th.as_tensor(obs)
        if isinstance(model.action_space, spaces.Discrete):
            q_values = policy.q_net(clean_t) if isinstance(model, DQN) else policy.quantile_net(clean_t).mean(dim=1)
            expected = q_values[th.arange(len(obs)), th.as_tensor(played)].numpy()
        else:
            actions = th.as_tensor(policy.scale_action(played), dtype=th.float32)
            expected = th.cat(policy.critic(clean_t, actions), dim=1).min(dim=1).values.numpy()
    values = attacked_value(model, obs, seen)
    assert values.shape == (len(obs),)
    assert values.dtype == np.float64
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-6)
    single = attacked_value(model, obs[0], seen[0])
    assert single.shape == ()
    np.testing.assert_allclose(single, expected[0], rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    "action_space", [spaces.MultiDiscrete([3, 2]), spaces.MultiBinary(3)], ids=["multi_discrete", "multi_binary"]
)
def test_mad_on_factored_action_distributions(action_space: spaces.Space) -> None:
    th.manual_seed(0)
    # PyTorch's default init (not SB3's gain-0.01 head): logits far from uniform, a KL float32 resolves
    policy = ActorCriticPolicy(spaces.Box(-1, 1, (3,)), action_space, _lr, net_arch=[16], ortho_init=False)
    obs = np.random.default_rng(0).uniform(-1, 1, (64, 3)).astype(np.float32)
    uniform = ObservationAttack(policy, "uniform").perturb(obs, EPS, np.random.default_rng(2))
    mad = ObservationAttack(policy, "mad").perturb(obs, EPS, np.random.default_rng(3))
    _assert_within(mad, obs, EPS)
    changes = [_factored_kl(policy, obs, seen) for seen in (uniform, mad)]
    assert changes[1] > changes[0] > 0


def _factored_kl(policy: ActorCriticPolicy, clean: np.ndarray, seen: np.ndarray) -> float:
    """Σ KL(π(·|clean) ‖ π(·|seen)) over the samples and the factors of the action."""
    factors = []
    with th.no_grad():
        for obs in (clean, seen):
            # read at once: get_distribution refills the policy's one distribution object
            distribution = policy.get_distribution(th.as_tensor(obs)).distribution
            factors.append(distribution if isinstance(distribution, list) else [distribution])
        return float(sum(th.distributions.kl_divergence(p, q).sum() for p, q in zip(*factors, strict=True)))


# ----------------------------------------------------------------------------------------------- no side effects


def _snapshot(model: Any) -> dict[str, Any]:
    policy = model.policy
    return dict(
        weights={k: v.detach().clone() for k, v in policy.state_dict().items()},
        grads=[None if p.grad is None else p.grad.clone() for p in policy.parameters()],
        modes=[m.training for m in policy.modules()],
        distributions=[dict(vars(m.action_dist)) for m in policy.modules() if hasattr(m, "action_dist")],
        torch_rng=th.get_rng_state(),
        numpy_rng=np.random.get_state()[1].copy(),
    )


def _assert_same_snapshot(before: dict[str, Any], after: dict[str, Any]) -> None:
    assert before["weights"].keys() == after["weights"].keys()
    assert all(th.equal(before["weights"][k], after["weights"][k]) for k in before["weights"])
    assert len(before["grads"]) == len(after["grads"])
    for a, b in zip(before["grads"], after["grads"], strict=True):
        assert (a is None and b is None) or (a is not None and b is not None and th.equal(a, b))
    assert before["modes"] == after["modes"]
    for a, b in zip(before["distributions"], after["distributions"], strict=True):  # the very same objects
        assert a.keys() == b.keys() and all(a[key] is b[key] for key in a)
    assert th.equal(before["torch_rng"], after["torch_rng"])
    np.testing.assert_array_equal(before["numpy_rng"], after["numpy_rng"])


@pytest.mark.parametrize("name", ["dqn", "sac", "gamid_td3", "ar_ddpg", "ppo_box", "ppo_discrete"])
def test_the_model_is_left_untouched(name: str) -> None:
    model = ALL_MODELS[name]()  # a fresh one: the test changes its modes and gradients
    obs = _observations(model)
    kinds = [kind for kind in ATTACK_KINDS if name in CRITIC_MODELS or kind not in ("fgsm", "pgd")]
    for training in (True, False):
        model.predict(obs[:2])  # fills the policy's action distribution object, which the attack must give back
        model.policy.set_training_mode(training)
        for index, parameter in enumerate(model.policy.parameters()):
            parameter.grad = th.full_like(parameter, 0.5) if index % 2 == 0 else None
        before = _snapshot(model)
        for kind in kinds:
            ObservationAttack(model, kind).perturb(obs, EPS, np.random.default_rng(0))
        if name in CRITIC_MODELS:
            attacked_value(model, obs, obs)
        _assert_same_snapshot(before, _snapshot(model))
        assert model.policy.training == training


def test_works_inside_no_grad_and_inference_mode() -> None:
    model = _model("td3")
    obs = _observations(model)
    for kind in GRADIENT_ATTACKS:
        attack = ObservationAttack(model, kind)
        expected = attack.perturb(obs, EPS, np.random.default_rng(5))
        with th.no_grad():
            np.testing.assert_array_equal(attack.perturb(obs, EPS, np.random.default_rng(5)), expected)
        with th.inference_mode():
            np.testing.assert_array_equal(attack.perturb(obs, EPS, np.random.default_rng(5)), expected)


@pytest.mark.parametrize("kind", ATTACK_KINDS)
def test_same_seed_same_perturbation(kind: str) -> None:
    model = _model("aeap")
    obs = _observations(model)
    attack = ObservationAttack(model, kind)
    first = attack.perturb(obs, EPS, np.random.default_rng(7))
    np.testing.assert_array_equal(attack.perturb(obs, EPS, np.random.default_rng(7)), first)
    other = attack.perturb(obs, EPS, np.random.default_rng(8))
    if kind in ("fgsm", "pgd"):  # deterministic: no random draw at all
        np.testing.assert_array_equal(other, first)
    else:
        assert not np.array_equal(other, first)


def test_step_size_default_and_constants() -> None:
    model = _model("td3")
    assert ObservationAttack(model, "pgd").step_size == pytest.approx(0.25)
    assert ObservationAttack(model, "pgd", n_steps=4).step_size == pytest.approx(0.625)
    assert ObservationAttack(model, "mad", n_steps=4, step_size=0.1).step_size == pytest.approx(0.1)
    assert ATTACK_KINDS == ("uniform", "gaussian", "fgsm", "pgd", "mad")
    assert GRADIENT_ATTACKS == ("fgsm", "pgd", "mad")
    # a bare policy works like its algorithm
    obs = _observations(model)
    np.testing.assert_array_equal(
        ObservationAttack(model.policy, "pgd").perturb(obs, EPS, np.random.default_rng(0)),
        ObservationAttack(model, "pgd").perturb(obs, EPS, np.random.default_rng(0)),
    )


# ---------------------------------------------------------------------------------------------------------- errors


@pytest.mark.parametrize("name", POLICY_MODELS)
@pytest.mark.parametrize("kind", ["fgsm", "pgd"])
def test_critic_attacks_need_a_q_critic(name: str, kind: str) -> None:
    model = _model(name)
    for build in (check_attack, ObservationAttack):
        with pytest.raises(ValueError, match=rf"kind='{kind}'.*has no Q critic.*'mad', 'uniform' or 'gaussian'"):
            build(model, kind)
    with pytest.raises(ValueError, match="attacked_value needs a model with a Q critic"):
        attacked_value(model, _observations(model), _observations(model))


def _lr(_: float) -> float:
    return 1e-3


@pytest.mark.parametrize(
    "policy",
    [
        lambda: MultiInputActorCriticPolicy(spaces.Dict({"x": spaces.Box(-1, 1, (2,))}), spaces.Discrete(2), _lr),
        lambda: ActorCriticPolicy(spaces.Box(0, 255, (4,), np.uint8), spaces.Discrete(2), _lr),
        lambda: ActorCriticPolicy(spaces.Discrete(5), spaces.Discrete(2), _lr),
    ],
    ids=["dict", "uint8", "discrete"],
)
def test_only_float_box_observations(policy: Callable[[], Any]) -> None:
    built = policy()
    for kind in ATTACK_KINDS:
        with pytest.raises(ValueError, match="float Box observation space"):
            check_attack(built, kind)
        with pytest.raises(ValueError, match="float Box observation space"):
            ObservationAttack(built, kind)


def test_recurrent_policies_get_the_random_kinds_only() -> None:
    model = RecurrentPPO("MlpLstmPolicy", "Pendulum-v1", n_steps=16, batch_size=16, policy_kwargs=dict(lstm_hidden_size=8))
    for kind in GRADIENT_ATTACKS:
        with pytest.raises(ValueError, match=rf"kind='{kind}'.*RecurrentPPO.*use 'uniform' or 'gaussian'"):
            ObservationAttack(model, kind)
    obs = _observations(model)
    for kind in RANDOM_KINDS:
        _assert_within(ObservationAttack(model, kind).perturb(obs, EPS, np.random.default_rng(0)), obs, EPS)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        (dict(kind="fgsm2"), ValueError, r"kind must be one of .*, got 'fgsm2'"),
        (dict(kind=""), ValueError, r"kind must be a non-empty string, got ''"),
        (dict(kind=3), TypeError, r"kind must be a string, got 3"),
        (dict(kind="pgd", n_steps=0), ValueError, r"n_steps must be in \[1, 10000\], got 0"),
        (dict(kind="pgd", n_steps=10**9), ValueError, r"n_steps must be in \[1, 10000\], got 1000000000"),
        (dict(kind="pgd", n_steps=1.5), TypeError, r"n_steps must be an int, got 1.5"),
        (dict(kind="pgd", n_steps=True), TypeError, r"n_steps must be an int, got True"),
        (dict(kind="pgd", step_size=0.0), ValueError, r"step_size must be in \[0.0001, 10\], got 0.0"),
        (dict(kind="mad", step_size=-1.0), ValueError, r"step_size must be in \[0.0001, 10\], got -1.0"),
        # float32-unsafe values that passed "> 0": α = step_size·ε overflows, or vanishes and the attack does nothing
        (dict(kind="pgd", step_size=1e300), ValueError, r"step_size must be in \[0.0001, 10\], got 1e\+300"),
        (dict(kind="mad", step_size=1e-30), ValueError, r"step_size must be in \[0.0001, 10\], got 1e-30"),
        (dict(kind="mad", step_size=float("nan")), ValueError, r"step_size must be a finite number, got nan"),
        (dict(kind="pgd", step_size="big"), TypeError, r"step_size must be a number, got 'big'"),
    ],
)
def test_bad_arguments(kwargs: dict[str, Any], error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        ObservationAttack(_model("td3"), **kwargs)


@pytest.mark.parametrize("kind", ["pgd", "mad"])
def test_attacks_at_the_bounds_stay_finite(kind: str) -> None:
    """At both ends of STEP_SIZE_RANGE and of the bound, the perturbed observation and the value stay finite."""
    from sb3_robust.evaluation.attacks import MAX_ATTACK_STEPS, MAX_BOUND, STEP_SIZE_RANGE

    model = _model("td3")
    obs = _observations(model, n=8)
    assert MAX_ATTACK_STEPS == 10_000 and STEP_SIZE_RANGE[0] <= 2.5 / MAX_ATTACK_STEPS  # the default step is in range
    for step_size in STEP_SIZE_RANGE:
        attack = ObservationAttack(model, kind, n_steps=3, step_size=step_size)
        for bound in (1e-6, MAX_BOUND):
            seen = attack.perturb(obs, bound, np.random.default_rng(0))
            assert np.isfinite(seen).all() and np.isfinite(attacked_value(model, obs, seen)).all(), (step_size, bound)
            _assert_within(seen, obs, bound)


def test_bad_model() -> None:
    for model in ("td3", None, th.nn.Linear(2, 2)):
        with pytest.raises(TypeError, match="model must be a Stable-Baselines3 algorithm or policy"):
            ObservationAttack(model, "uniform")
        with pytest.raises(TypeError, match="model must be a Stable-Baselines3 algorithm or policy"):
            check_attack(model, "uniform")


@pytest.mark.parametrize(
    ("bound", "error", "match"),
    [
        (-0.1, ValueError, r"bound must be in \[0, 1e\+07\], got -0.1"),
        (1e30, ValueError, r"bound must be in \[0, 1e\+07\], got 1e\+30"),  # obs + δ would lose the observation
        (float("nan"), ValueError, r"bound must be a finite number, got nan"),
        (float("inf"), ValueError, r"bound must be a finite number, got inf"),
        (
            np.array([0.1, -0.1, 0.0]),
            ValueError,
            r"bound must be in \[0, 1e\+07\] \(MAX_BOUND\), got array\(\[ 0.1, -0.1,  0. \]\)",
        ),
        (np.array([0.1, np.inf, 0.0]), ValueError, r"bound must be finite"),
        (np.array([0.1, 0.2]), ValueError, r"bound must broadcast to the observation's shape \(64, 3\), got shape \(2,\)"),
        (np.full((2, 64, 3), 0.1), ValueError, r"bound must broadcast to the observation's shape"),
        ("0.1", TypeError, r"bound must be a number or an array of numbers, got '0.1'"),
        (True, TypeError, r"bound must be a number or an array of numbers, got True"),
    ],
)
def test_bad_bound(bound: Any, error: type[Exception], match: str) -> None:
    model = _model("td3")
    with pytest.raises(error, match=match):
        ObservationAttack(model, "pgd").perturb(_observations(model), bound, np.random.default_rng(0))


def test_bad_observation_and_rng() -> None:
    model = _model("td3")
    attack = ObservationAttack(model, "uniform")
    obs = _observations(model)
    rng = np.random.default_rng(0)
    with pytest.raises(TypeError, match="obs must be a numpy array of floats"):
        attack.perturb(obs.tolist(), EPS, rng)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="obs must be a numpy array of floats"):
        attack.perturb(obs.astype(np.int64), EPS, rng)
    with pytest.raises(ValueError, match=r"obs must have the observation space's shape \(3,\).*got shape \(64, 4\)"):
        attack.perturb(np.zeros((64, 4), np.float32), EPS, rng)
    with pytest.raises(ValueError, match="obs must be finite"):
        attack.perturb(np.full(3, np.nan, np.float32), EPS, rng)
    for bad_rng in (0, np.random.RandomState(0), None):
        with pytest.raises(TypeError, match=r"rng must be a numpy\.random\.Generator"):
            attack.perturb(obs, EPS, bad_rng)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"obs_seen must have the shape of obs_clean \(64, 3\), got shape \(3,\)"):
        attacked_value(model, obs, obs[0])
