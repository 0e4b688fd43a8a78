"""
Shared tests of every sb3_robust algorithm, driven by one ``ALGO_CASES`` table.

Every test is parametrized over the table; what a test does (which env, which arguments, which checks) is chosen
from the row's capability fields, never from the algorithm's name. A test whose capability a row lacks is
*skipped* with a reason naming the capability, never silently passed.

Adding an algorithm: append one :class:`AlgoCase` row (two if it has modes that take different code paths):

- ``id``, ``algo``, ``env_id``: the pytest id, the class, a cheap registered env whose action space is one of the
  row's ``action_spaces`` (``Pendulum-v1`` for Box, ``CartPole-v1`` for Discrete).
- ``kwargs``: tiny keyword arguments (``policy_kwargs=dict(net_arch=[16])``, ``batch_size=32``; off-policy:
  ``learning_starts=100``; on-policy: a rollout short enough for ``learn_steps`` to give several updates).
  Always keywords: only ``policy`` and ``env`` are passed positionally.
- ``kind``: ``"off_policy"`` (an SB3 ``OffPolicyAlgorithm``: the tests read ``replay_buffer``, may override
  ``learning_starts``/``buffer_size``, and expect exactly ``learn_steps`` steps) or ``"on_policy"`` (no replay
  buffer; ``num_timesteps`` may overshoot the budget to finish a rollout, updates are counted by ``_n_updates``).
- ``action_spaces``: the kinds of action space the algorithm accepts, a subset of ``ACTION_KINDS``
  (``"box"``, ``"discrete"``). The unsupported-space tests build (``TypeError``), load and ``set_env``
  (``TypeError`` or SB3's ``ValueError``) with a kind outside it and expect the message to name the action space;
  image (CNN) and HER envs are built with the row env's kind.
- ``her``: the algorithm trains with SB3's ``HerReplayBuffer`` and a ``MultiInputPolicy`` (off-policy only):
  switches on ``test_her_multi_input`` on ``BitFlippingEnv`` (continuous for Box, discrete for Discrete).
- ``action_noise``: the algorithm accepts an SB3 ``ActionNoise`` (``action_noise=``): the determinism test then
  trains with a ``NormalActionNoise`` of the env's action shape.
- ``cnn``: the algorithm has a ``CnnPolicy``: switches on ``test_cnn_policy`` on SB3's ``FakeImageEnv``.
- ``extra_state``: a function ``model -> nested dict/list of tensors and plain values`` holding the state that is
  not a network parameter (counters, generators, learned scalars, hyperparameters); save/load must keep it.
- ``learn_steps`` (default 200): the budget of the short learning runs; updates must happen within it.
- ``policy`` (default ``"MlpPolicy"``): the policy alias for the row's env.

Every row runs, whatever its capabilities: the run smoke, save/load (parameters, predict, ``extra_state``, learning
continues), seeded determinism, predict shapes, multi-env, callbacks and progress bar, tensorboard, get/set_parameters,
set_env, the unsupported-space tests, and train/eval mode (a BatchNorm + Dropout features extractor in every network
of the policy; the names of target networks end in ``_target``, which must stay in eval mode). Updates are counted by
``model._n_updates`` (SB3's ``BaseAlgorithm`` counter), which every algorithm must advance in ``train()``.

``test_case_table`` checks each row against its class (off/on-policy base class, policy aliases for ``her``/``cnn``,
an ``action_noise`` argument, every declared action kind accepted, the env's action kind declared), so a wrong
capability fails loudly instead of skipping a test that should run.
"""

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import BitFlippingEnv, FakeImageEnv, IdentityEnvMultiDiscrete
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.preprocessing import get_flattened_obs_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_robust import AEAP, ActionRobustDDPG, CVaRActorCritic, CVaRReinforce, GamidTD3, RobustDQN
from sb3_robust.robust_dqn import WorstFractionReplayBuffer

#: the action-space kinds a row may declare in ``action_spaces``
ACTION_KINDS = ("box", "discrete")
#: the algorithm kinds a row may declare in ``kind``
ALGO_KINDS = ("off_policy", "on_policy")
#: what an action-space error must say (SB3's ValueError "Action spaces do not match", our TypeError "env.action_space")
ACTION_SPACE_MESSAGE = r"(?i)action[_ ]space"
#: a registered env per action-space kind, for the unsupported-space tests
ENV_OF_KIND: dict[str, Callable[[], gym.Env]] = {
    "discrete": lambda: gym.make("CartPole-v1"),
    "box": lambda: gym.make("Pendulum-v1"),
    # for an algorithm that accepts both Box and Discrete
    "multi_discrete": lambda: IdentityEnvMultiDiscrete(dim=2),
}
#: an action space per kind, for the wrappers that keep an env's observations and change its actions
SPACE_OF_KIND: dict[str, spaces.Space] = {
    "discrete": spaces.Discrete(2),
    "box": spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32),
    "multi_discrete": spaces.MultiDiscrete([2, 2]),
}


def _ar_ddpg_extra_state(model: ActionRobustDDPG) -> dict[str, Any]:
    return {
        "adversary": {k: v.clone() for k, v in model.policy.adversary.state_dict().items()},
        "adversary_target": {k: v.clone() for k, v in model.policy.adversary_target.state_dict().items()},
        "adversary_optimizer_steps": [
            s["step"].item() for s in model.policy.adversary.optimizer.state_dict()["state"].values()
        ],
        "n_adversary_actions": model._n_adversary_actions,
        "n_policy_actions": model._n_policy_actions,
        "mixture_rng": model._mixture_rng.bit_generator.state,
        "hyperparams": (model.mixture, model.alpha, model.n_actor_steps, model.flip_schedule, model.other_player),
    }


def _gamid_extra_state(model: GamidTD3) -> dict[str, Any]:
    return {
        "actor_rng": model._actor_rng.bit_generator.state,
        "temperature": (model.temperature, model.temperature_initial, model.temperature_final, model.temperature_fraction),
        "hyperparams": (model.random_actor_prob, model.mixture_std, model.policy.n_actors, model.policy.random_actor_prob),
        "noise": None
        if model.action_noise is None
        else (type(model.action_noise).__name__, model.action_noise._sigma.tolist()),
    }


def _aeap_extra_state(model: AEAP) -> dict[str, Any]:
    return {
        "active": model.actor.active.clone(),
        "active_target": model.actor_target.active.clone(),
        "actor_rng": model._actor_rng.bit_generator.state,
        "acting_actors": None if model._acting_actors is None else model._acting_actors.tolist(),
        "next_prune": model._next_prune,
        "history": [(r["timestep"], r["active"], r["performance"], r["redundancy"]) for r in model.pruning_history],
        "hyperparams": (model.preset, model.pruning, model.performance_threshold, model.distance_coef, model.target_actor),
    }


def _cvar_reinforce_extra_state(model: CVaRReinforce) -> dict[str, Any]:
    return {
        "lagrange_multiplier": model.lagrange_multiplier.clone(),
        "lagrange_multiplier_max": model.lagrange_multiplier_max.clone(),
        "nu": model.nu.clone(),
        "nu_initialised": model._nu_initialised,
        "cost_range": model._cost_range,
        "optimizer_steps": [s["step"].item() for s in model.policy.optimizer.state_dict()["state"].values()],
        "hyperparams": (model.constraint, model.confidence, model.threshold, model.reward_scale, model.step_size_exponents),
    }


def _cvar_ac_extra_state(model: CVaRActorCritic) -> dict[str, Any]:
    return {
        "lagrange_multiplier": model.lagrange_multiplier.clone(),
        "lagrange_multiplier_max": model.lagrange_multiplier_max.clone(),
        "nu": model.nu.clone(),
        "cost_range": model._cost_range,
        "optimizer_steps": [s["step"].item() for s in model.policy.optimizer.state_dict()["state"].values()],
        "learning_rates": [group["lr"] for group in model.policy.optimizer.param_groups],  # θ's ζ_2(k), the critic's
        "hyperparams": (
            model.confidence,
            model.threshold,
            model.reward_scale,
            model.step_size_exponents,
            model.spsa_delta,
            model.use_rms_prop,
            model.rms_prop_eps,
        ),
    }


def _robust_dqn_extra_state(model: RobustDQN) -> dict[str, Any]:
    adversary = model.policy.adversary
    return {
        "adversary": None if adversary is None else {k: v.clone() for k, v in adversary.state_dict().items()},
        "adversary_optimizer_steps": None
        if adversary is None
        else [s["step"].item() for s in adversary.optimizer.state_dict()["state"].values()],
        "exploration_rate": model.exploration_rate,
        "n_calls": model._n_calls,
        "hyperparams": (
            model.loss_alpha,
            model.loss_scale,
            model.adversary_budget,
            model.attenuation,
            model.adversary_temperature,
            model.protagonist_steps,
            model.adversary_steps,
            model.worst_fraction,
            model.worst_fraction_episodes,
            model.worst_fraction_start,
            model.policy.dueling,
        ),
    }


@dataclass(frozen=True)
class AlgoCase:
    """One algorithm configuration for the shared tests; the fields are described in the module docstring."""

    id: str
    algo: type[BaseAlgorithm]
    env_id: str
    kwargs: dict[str, Any]
    kind: Literal["off_policy", "on_policy"]
    action_spaces: tuple[str, ...]
    her: bool = False
    action_noise: bool = False
    cnn: bool = False
    extra_state: Callable[[Any], Any] | None = None
    learn_steps: int = 200
    policy: str = "MlpPolicy"

    def __post_init__(self) -> None:
        if self.kind not in ALGO_KINDS:
            raise ValueError(f"{self.id}: kind must be one of {ALGO_KINDS}, got {self.kind!r}")
        if not self.action_spaces or not set(self.action_spaces) <= set(ACTION_KINDS):
            raise ValueError(
                f"{self.id}: action_spaces must be a non-empty subset of {ACTION_KINDS}, got {self.action_spaces}"
            )
        for name in ("her", "action_noise", "cnn"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{self.id}: {name} must be a bool, got {getattr(self, name)!r}")
        if self.her and self.kind != "off_policy":
            raise ValueError(f"{self.id}: her=True needs kind='off_policy' (HerReplayBuffer is a replay buffer)")


TINY_OFF_POLICY = dict(learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[16]))
AR_DDPG_CAPABILITIES = dict(
    kind="off_policy", action_spaces=("box",), her=True, action_noise=True, cnn=True, extra_state=_ar_ddpg_extra_state
)
ENSEMBLE_CAPABILITIES = dict(kind="off_policy", action_spaces=("box",), her=True, action_noise=True, cnn=True)

ALGO_CASES = [
    AlgoCase(
        "ar_ddpg_pr",
        ActionRobustDDPG,
        "Pendulum-v1",
        dict(mixture="probabilistic", alpha=0.3, n_actor_steps=2, **TINY_OFF_POLICY),
        **AR_DDPG_CAPABILITIES,
    ),
    AlgoCase(
        "ar_ddpg_nr",
        ActionRobustDDPG,
        "Pendulum-v1",
        dict(mixture="noisy", alpha=0.2, n_actor_steps=1, other_player="online", **TINY_OFF_POLICY),
        **AR_DDPG_CAPABILITIES,
    ),
    AlgoCase(
        "gamid_td3",
        GamidTD3,
        "Pendulum-v1",
        dict(random_actor_prob=0.2, **{**TINY_OFF_POLICY, "policy_kwargs": dict(net_arch=[16], n_actors=3)}),
        **ENSEMBLE_CAPABILITIES,
        extra_state=_gamid_extra_state,
    ),
    AlgoCase(
        # aggressive preset, pruning every 60 steps: the saved model has a pruned active set
        "aeap",
        AEAP,
        "Pendulum-v1",
        dict(preset="aggressive", prune_interval=60, target_actor="max", **TINY_OFF_POLICY),
        **ENSEMBLE_CAPABILITIES,
        extra_state=_aeap_extra_state,
    ),
    AlgoCase(
        # everything on: the observation adversary (2 protagonist steps, 1 adversary step), Cauchy loss, and the
        # worst half of every 2 episodes (CartPole's random episodes are ~20 steps: several rounds in 200 steps)
        "robust_dqn",
        RobustDQN,
        "CartPole-v1",
        dict(
            loss_alpha=0.0,
            adversary_budget=0.05,
            protagonist_steps=2,
            adversary_steps=1,
            worst_fraction=0.5,
            worst_fraction_episodes=2,
            **TINY_OFF_POLICY,
        ),
        kind="off_policy",
        action_spaces=("discrete",),
        extra_state=_robust_dqn_extra_state,
    ),
    AlgoCase(
        # the robustness off (pseudo-Huber loss, SB3's buffer): HER and images, which the adversary refuses
        "robust_dqn_plain",
        RobustDQN,
        "CartPole-v1",
        dict(loss_alpha=1.0, **TINY_OFF_POLICY),
        kind="off_policy",
        action_spaces=("discrete",),
        her=True,
        cnn=True,
        extra_state=_robust_dqn_extra_state,
    ),
    AlgoCase(
        # CartPole's random episodes are ~20 steps: several updates of 2 episodes in 200 steps; a threshold the
        # random policy violates, so λ and ν move
        "cvar_reinforce",
        CVaRReinforce,
        "CartPole-v1",
        dict(
            constraint="cvar", threshold=-30.0, lagrange_init=1.0, n_episodes_per_update=2, policy_kwargs=dict(net_arch=[16])
        ),
        kind="on_policy",
        action_spaces=("box", "discrete"),
        cnn=True,
        extra_state=_cvar_reinforce_extra_state,
    ),
    AlgoCase(
        # the chance constraint, Box actions: Pendulum's episodes are 200 steps, one episode per update (two updates:
        # a train() logs what the next iteration's dump writes)
        "cvar_reinforce_var",
        CVaRReinforce,
        "Pendulum-v1",
        dict(constraint="var", threshold=1000.0, n_episodes_per_update=1, policy_kwargs=dict(net_arch=[16])),
        kind="on_policy",
        action_spaces=("box", "discrete"),
        cnn=True,
        extra_state=_cvar_reinforce_extra_state,
        learn_steps=400,
    ),
    AlgoCase(
        # A2C's rollouts of 8 steps (25 updates in 200 steps) on the augmented state (s, x); a threshold CartPole's
        # random episodes violate and λ_0 > 0, so λ and ν move
        "cvar_ac",
        CVaRActorCritic,
        "CartPole-v1",
        dict(threshold=-30.0, lagrange_init=1.0, n_steps=8, policy_kwargs=dict(net_arch=[16])),
        kind="on_policy",
        action_spaces=("box", "discrete"),
        extra_state=_cvar_ac_extra_state,
    ),
]


# ----------------------------------------------------------------------------------------------------------- helpers


def _require(case: AlgoCase, capability: str) -> None:
    """Skip the test unless the row has ``capability`` (a bool field)."""
    if not getattr(case, capability):
        pytest.skip(f"{case.id}: needs capability {capability!r} ({case.algo.__name__}'s row has {capability}=False)")


def _space_kind(space: spaces.Space) -> str:
    if isinstance(space, spaces.Box):
        return "box"
    if isinstance(space, spaces.Discrete):
        return "discrete"
    return type(space).__name__


def _env_action_space(case: AlgoCase) -> spaces.Space:
    env = gym.make(case.env_id)
    env.close()
    return env.action_space


def _env_kind(case: AlgoCase) -> str:
    """The action-space kind of the row's env (the kind the image and HER envs are built with)."""
    return _space_kind(_env_action_space(case))


def _unsupported_kind(case: AlgoCase) -> str:
    """The first action-space kind the row does not accept (Box-only → discrete, Discrete-only → box)."""
    return next(kind for kind in ENV_OF_KIND if kind not in case.action_spaces)


class _ReplaceActionSpace(gym.ActionWrapper):
    """Keeps the env's observations and shows ``action_space`` instead of its own (for the space checks)."""

    def __init__(self, env: gym.Env, action_space: spaces.Space) -> None:
        super().__init__(env)
        self.action_space = action_space

    def action(self, action: Any) -> Any:
        return self.env.action_space.sample()


def _off_policy(case: AlgoCase, **overrides: Any) -> dict[str, Any]:
    """Replay-buffer settings (``learning_starts``, ``buffer_size``): for off-policy rows only."""
    return overrides if case.kind == "off_policy" else {}


def _policy_kwargs(case: AlgoCase, **overrides: Any) -> dict[str, Any]:
    return {**case.kwargs.get("policy_kwargs", {}), **overrides}


def _make(case: AlgoCase, env: Any = None, policy: str | None = None, **overrides: Any) -> BaseAlgorithm:
    kwargs = {**case.kwargs, **overrides}
    return case.algo(policy or case.policy, env if env is not None else case.env_id, **kwargs)


def _params(model: BaseAlgorithm) -> dict[str, th.Tensor]:
    return {k: v.detach().clone() for k, v in model.policy.state_dict().items()}


def _obs_batch(model: BaseAlgorithm, n: int = 5) -> np.ndarray:
    return np.stack([model.observation_space.sample() for _ in range(n)])


def _assert_same_state(a: Any, b: Any) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _assert_same_state(a[key], b[key])
    elif isinstance(a, th.Tensor):
        th.testing.assert_close(a, b, rtol=0, atol=0)
    else:
        assert a == b


def _assert_timesteps(case: AlgoCase, model: BaseAlgorithm, expected: int) -> None:
    """Off-policy algorithms stop at the budget; on-policy ones may finish their rollout past it."""
    if case.kind == "off_policy":
        assert model.num_timesteps == expected
    else:
        assert model.num_timesteps >= expected


def _assert_actions_in(space: spaces.Space, actions: np.ndarray, batch: int | None = None) -> None:
    expected_shape = space.shape if batch is None else (batch, *space.shape)
    assert actions.shape == expected_shape
    for action in [actions] if batch is None else actions:
        assert space.contains(action), f"{action!r} not in {space}"


pytestmark = pytest.mark.parametrize("case", ALGO_CASES, ids=[c.id for c in ALGO_CASES])


# ------------------------------------------------------------------------------------------------------ the table


def test_case_table(case: AlgoCase) -> None:
    """The row's capabilities agree with its class, so a wrong tag cannot silently skip a test."""
    assert (case.kind == "off_policy") == issubclass(case.algo, OffPolicyAlgorithm)
    assert _env_kind(case) in case.action_spaces, f"{case.env_id} has an action space the row does not declare"
    assert case.policy in case.algo.policy_aliases
    assert ("MultiInputPolicy" in case.algo.policy_aliases) >= case.her
    assert ("CnnPolicy" in case.algo.policy_aliases) >= case.cnn
    assert ("action_noise" in inspect.signature(case.algo).parameters) >= case.action_noise
    # every declared action-space kind is accepted (the others are refused: test_unsupported_action_space)
    for kind in case.action_spaces:
        _make(case, env=ENV_OF_KIND[kind]())
    assert [c.id for c in ALGO_CASES].count(case.id) == 1


# ----------------------------------------------------------------------------------------------- learning and I/O


def test_run_smoke(case: AlgoCase) -> None:
    model = _make(case, seed=0)
    model.learn(case.learn_steps)
    _assert_timesteps(case, model, case.learn_steps)
    assert model._n_updates > 0


def test_save_load(case: AlgoCase, tmp_path) -> None:
    model = _make(case, seed=1)
    model.learn(case.learn_steps)
    obs = _obs_batch(model)
    before_action, _ = model.predict(obs, deterministic=True)
    before_params = _params(model)
    before_extra = case.extra_state(model) if case.extra_state else None
    before_steps = model.num_timesteps
    model.save(tmp_path / "model.zip")
    del model

    loaded = case.algo.load(tmp_path / "model.zip", env=make_vec_env(case.env_id, n_envs=1))
    _assert_same_state(before_params, _params(loaded))
    after_action, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(before_action, after_action)
    if case.extra_state:
        _assert_same_state(before_extra, case.extra_state(loaded))
    # learning continues from where it stopped
    n_updates = loaded._n_updates
    loaded.learn(case.learn_steps, reset_num_timesteps=False)
    _assert_timesteps(case, loaded, before_steps + case.learn_steps)
    assert loaded._n_updates > n_updates
    changed = [k for k, v in _params(loaded).items() if not th.equal(v, before_params[k])]
    assert changed, "no parameter changed after learning continued"


def test_seeded_determinism(case: AlgoCase) -> None:
    noise_kwargs: dict[str, Any] = {}
    if case.action_noise:
        shape = _env_action_space(case).shape
        noise_kwargs = dict(action_noise=NormalActionNoise(np.zeros(shape), 0.1 * np.ones(shape)))
    runs = []
    for _ in range(2):
        model = _make(case, seed=3, **noise_kwargs)
        model.learn(case.learn_steps)
        runs.append(_params(model))
    _assert_same_state(runs[0], runs[1])


def test_predict_shapes(case: AlgoCase) -> None:
    model = _make(case, seed=0)
    action, state = model.predict(model.observation_space.sample(), deterministic=True)
    _assert_actions_in(model.action_space, action)
    assert state is None
    actions, _ = model.predict(_obs_batch(model, 7), deterministic=True)
    _assert_actions_in(model.action_space, actions, batch=7)
    # stochastic (exploration-free) predict keeps the shapes too
    actions, _ = model.predict(_obs_batch(model, 7), deterministic=False)
    _assert_actions_in(model.action_space, actions, batch=7)


def test_multi_env(case: AlgoCase) -> None:
    env = make_vec_env(case.env_id, n_envs=2, seed=0)
    model = _make(case, env=env, seed=0)
    model.learn(case.learn_steps)
    assert model.n_envs == 2
    assert model.num_timesteps >= case.learn_steps
    assert model._n_updates > 0
    if isinstance(getattr(model, "replay_buffer", None), WorstFractionReplayBuffer):
        # one transition per row, staged per env before admission: every transition of both envs reached it
        assert model.replay_buffer.n_transitions_added == model.num_timesteps
        assert model.replay_buffer.n_episodes_ranked > 0
    elif case.kind == "off_policy":
        # each buffer row holds one transition per env
        assert model.replay_buffer.pos * 2 >= case.learn_steps or model.replay_buffer.full


def test_callbacks_and_progress_bar(case: AlgoCase, tmp_path) -> None:
    model = _make(case, seed=0)
    eval_callback = EvalCallback(
        make_vec_env(case.env_id, n_envs=1), n_eval_episodes=1, eval_freq=100, log_path=str(tmp_path), warn=False
    )
    checkpoint = CheckpointCallback(save_freq=100, save_path=str(tmp_path / "ckpt"))
    model.learn(case.learn_steps, callback=[eval_callback, checkpoint], progress_bar=True)
    assert (tmp_path / "evaluations.npz").is_file()
    assert len(list((tmp_path / "ckpt").glob("*.zip"))) >= 1
    # the checkpoint loads back
    case.algo.load(next((tmp_path / "ckpt").glob("*.zip")))


def test_tensorboard_log(case: AlgoCase, tmp_path) -> None:
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = _make(case, seed=0, tensorboard_log=str(tmp_path))
    model.learn(case.learn_steps, log_interval=1)
    event_files = list(tmp_path.glob("**/events.out.tfevents*"))
    assert event_files, f"no tensorboard event file under {tmp_path}"
    tags = set()
    for path in event_files:
        accumulator = EventAccumulator(str(path))
        accumulator.Reload()
        tags |= set(accumulator.Tags()["scalars"])
    assert any(tag.startswith("train/") for tag in tags), f"no train/ scalar logged: {sorted(tags)}"
    # the run is named after the algorithm, as SB3's own algorithms name theirs
    assert [path.name for path in tmp_path.iterdir()] == [f"{case.algo.__name__}_1"]


def test_learn_warns_before_the_warm_up_ends(case: AlgoCase) -> None:
    """A budget that ends before learning_starts makes no gradient step: learn() says so, at the caller's line."""
    if case.kind != "off_policy":
        pytest.skip(f"{case.id}: on-policy rows have no warm-up")
    model = _make(case, seed=0, learning_starts=100)
    with pytest.warns(UserWarning, match=r"learn\(total_timesteps=60\) ends at step 60, before learning_starts=100") as record:
        model.learn(60)
    assert model._n_updates == 0
    assert record[0].filename == __file__


@pytest.mark.skipif(not th.cuda.is_available(), reason="no CUDA device")
def test_cuda(case: AlgoCase, tmp_path) -> None:
    model = _make(case, seed=0, device="cuda")
    assert model.device.type == "cuda"
    model.learn(case.learn_steps)
    model.save(tmp_path / "model.zip")
    loaded = case.algo.load(tmp_path / "model.zip", device="cuda")
    obs = model.observation_space.sample()
    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


# ------------------------------------------------------------------------------------------- parameters and envs


def test_get_set_parameters(case: AlgoCase) -> None:
    source, target = _make(case, seed=0), _make(case, seed=1)
    obs = _obs_batch(source)
    params = source.get_parameters()
    # every saved torch object is there: the policy and each optimizer
    assert set(params) == set(source._get_torch_save_params()[0])
    source_params = _params(source)
    assert any(not th.equal(v, source_params[k]) for k, v in _params(target).items()), "seeds gave equal weights"

    target.set_parameters(params)
    _assert_same_state(source_params, _params(target))
    np.testing.assert_array_equal(source.predict(obs, deterministic=True)[0], target.predict(obs, deterministic=True)[0])

    with pytest.raises(ValueError, match="invalid object name"):
        target.set_parameters({"not_a_module": {}})
    # exact_match=True wants every object (the optimizers too) ...
    with pytest.raises(ValueError, match="do not match"):
        target.set_parameters({"policy": params["policy"]})
    # ... exact_match=False updates only what is given, even part of a state dict
    other = _make(case, seed=2)
    before = _params(other)
    key = next(iter(params["policy"]))
    other.set_parameters({"policy": {key: params["policy"][key]}}, exact_match=False)
    after = _params(other)
    th.testing.assert_close(after[key], params["policy"][key], rtol=0, atol=0)
    _assert_same_state({k: v for k, v in before.items() if k != key}, {k: v for k, v in after.items() if k != key})


def test_set_env(case: AlgoCase) -> None:
    model = _make(case, seed=0)
    model.learn(case.learn_steps)
    steps, n_updates = model.num_timesteps, model._n_updates
    model.set_env(make_vec_env(case.env_id, n_envs=1, seed=1))
    model.learn(case.learn_steps, reset_num_timesteps=False)
    _assert_timesteps(case, model, steps + case.learn_steps)
    assert model._n_updates > n_updates

    # same observations, an action space of a kind the algorithm does not accept
    unsupported = _ReplaceActionSpace(gym.make(case.env_id), SPACE_OF_KIND[_unsupported_kind(case)])
    with pytest.raises((TypeError, ValueError), match=ACTION_SPACE_MESSAGE):
        model.set_env(unsupported)
    # same observations, a supported kind of action space that is not the model's
    other_space = model.action_space
    other_space = (
        spaces.Box(-1.0, 1.0, shape=(other_space.shape[0] + 1,), dtype=np.float32)
        if isinstance(other_space, spaces.Box)
        else spaces.Discrete(int(other_space.n) + 1)
    )
    with pytest.raises(ValueError, match=ACTION_SPACE_MESSAGE):
        model.set_env(_ReplaceActionSpace(gym.make(case.env_id), other_space))


def test_unsupported_action_space(case: AlgoCase) -> None:
    kind = _unsupported_kind(case)
    with pytest.raises(TypeError, match="action_space"):
        _make(case, env=ENV_OF_KIND[kind]())


def test_unsupported_action_space_at_load(case: AlgoCase, tmp_path) -> None:
    _make(case, seed=0).save(tmp_path / "model.zip")
    # the observations match, so only the action-space check can refuse the env
    unsupported = _ReplaceActionSpace(gym.make(case.env_id), SPACE_OF_KIND[_unsupported_kind(case)])
    with pytest.raises((TypeError, ValueError), match=ACTION_SPACE_MESSAGE):
        case.algo.load(tmp_path / "model.zip", env=unsupported)


# ------------------------------------------------------------------------------------------- policies and modes


def test_her_multi_input(case: AlgoCase) -> None:
    """Goal-conditioned Dict observations with SB3's HerReplayBuffer and the MultiInputPolicy."""
    _require(case, "her")
    env = BitFlippingEnv(n_bits=4, continuous=_env_kind(case) == "box", max_steps=4)
    model = _make(
        case,
        env=env,
        policy="MultiInputPolicy",
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=2, goal_selection_strategy="future"),
        learning_starts=50,
        seed=0,
    )
    model.learn(150)
    assert model._n_updates > 0
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    _assert_actions_in(env.action_space, action)


def test_cnn_policy(case: AlgoCase, tmp_path) -> None:
    """CnnPolicy on small images (SB3's test_cnn): updates happen, predict has the action shape, save/load keeps it."""
    _require(case, "cnn")
    env = FakeImageEnv(screen_height=36, screen_width=36, n_channels=1, discrete=_env_kind(case) == "discrete")
    model = _make(
        case,
        env=env,
        policy="CnnPolicy",
        seed=0,
        policy_kwargs=dict(net_arch=[16], features_extractor_kwargs=dict(features_dim=16)),
        **_off_policy(case, buffer_size=100, learning_starts=20),
    )
    model.learn(60)
    assert model._n_updates > 0
    obs = np.stack([env.observation_space.sample() for _ in range(3)])
    action, _ = model.predict(obs[0], deterministic=True)
    _assert_actions_in(env.action_space, action)
    actions, _ = model.predict(obs, deterministic=True)
    _assert_actions_in(env.action_space, actions, batch=3)

    model.save(tmp_path / "cnn.zip")
    loaded = case.algo.load(tmp_path / "cnn.zip", env=env)
    np.testing.assert_array_equal(actions, loaded.predict(obs, deterministic=True)[0])


class BatchNormDropoutExtractor(BaseFeaturesExtractor):
    """Flatten → Linear → BatchNorm1d → Dropout(0.5): its output depends on train/eval mode (SB3's test_train_eval_mode)."""

    def __init__(self, observation_space: spaces.Space, features_dim: int = 16) -> None:
        super().__init__(observation_space, features_dim)
        self.net = nn.Sequential(
            nn.Flatten(),
            nn.Linear(get_flattened_obs_dim(observation_space), features_dim),
            nn.BatchNorm1d(features_dim),
            nn.Dropout(0.5),
        )

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.net(observations)


_MODE_MODULES = (nn.modules.batchnorm._BatchNorm, nn.modules.dropout._DropoutNd)


def _norm_stats(policy: nn.Module) -> dict[str, dict[str, th.Tensor]]:
    """Running statistics of every batch-norm module of the policy: module name → buffer name → copy."""
    return {
        name: {buffer_name: buffer.clone() for buffer_name, buffer in module.named_buffers()}
        for name, module in policy.named_modules()
        if isinstance(module, nn.modules.batchnorm._BatchNorm)
    }


def _is_target(name: str) -> bool:
    return any(part.endswith("_target") for part in name.split("."))


def _record_mode_calls(model: BaseAlgorithm) -> list[tuple[bool, str, bool]]:
    """
    Record ``(inside train(), module name, module.training)`` for each forward of a batch-norm or dropout module.

    ``model.train`` is wrapped (on the instance) so calls from the gradient updates can be told from rollouts.
    """
    calls: list[tuple[bool, str, bool]] = []
    inside_train = [False]
    for name, module in model.policy.named_modules():
        if isinstance(module, _MODE_MODULES):
            module.register_forward_hook(lambda mod, _in, _out, name=name: calls.append((inside_train[0], name, mod.training)))
    original_train = model.train

    def train(*args: Any, **kwargs: Any) -> None:
        inside_train[0] = True
        try:
            original_train(*args, **kwargs)
        finally:
            inside_train[0] = False

    model.train = train  # type: ignore[method-assign]
    return calls


def _assert_eval_predict(model: BaseAlgorithm, calls: list[tuple[bool, str, bool]]) -> None:
    """predict() puts every module of the policy in eval mode: repeatable actions, batch-norm statistics untouched."""
    model.policy.set_training_mode(True)
    obs = _obs_batch(model, 8)
    stats = _norm_stats(model.policy)
    calls.clear()
    first, _ = model.predict(obs, deterministic=True)
    for _ in range(3):
        np.testing.assert_array_equal(first, model.predict(obs, deterministic=True)[0])
    assert calls, "predict used no batch-norm/dropout module"
    assert not [name for _, name, training in calls if training], "predict ran modules in training mode"
    in_train = [name for name, module in model.policy.named_modules() if module.training]
    assert not in_train, f"still in training mode after predict: {in_train}"
    _assert_same_state(stats, _norm_stats(model.policy))


def test_train_eval_mode(case: AlgoCase) -> None:
    """Batch norm and dropout: eval mode for predict and rollouts, train mode for the updates (SB3's test_train_eval_mode)."""
    model = _make(
        case,
        seed=0,
        policy_kwargs=_policy_kwargs(
            case, features_extractor_class=BatchNormDropoutExtractor, features_extractor_kwargs=dict(features_dim=16)
        ),
        **_off_policy(case, learning_starts=20),
    )
    policy = model.policy
    # every features extractor of every network (the adversary's and the targets' included) is the test's
    extractors = {name: type(m) for name, m in policy.named_modules() if isinstance(m, BaseFeaturesExtractor)}
    assert extractors and set(extractors.values()) == {BatchNormDropoutExtractor}, extractors

    # set_training_mode reaches every module: eval for all, train for all but the target networks
    policy.set_training_mode(False)
    in_train = [name for name, module in policy.named_modules() if module.training]
    assert not in_train, f"in training mode after set_training_mode(False): {in_train}"
    policy.set_training_mode(True)
    in_eval = [name for name, module in policy.named_modules() if name and not module.training and not _is_target(name)]
    assert not in_eval, f"in eval mode after set_training_mode(True): {in_eval}"
    in_train = [name for name, module in policy.named_modules() if module.training and _is_target(name)]
    assert not in_train, f"target networks in training mode: {in_train}"

    calls = _record_mode_calls(model)
    _assert_eval_predict(model, calls)

    # learn: rollouts in eval mode, updates in train mode (targets always in eval mode)
    stats_before = _norm_stats(policy)
    calls.clear()
    model.learn(case.learn_steps)
    assert model._n_updates > 0
    outside = sorted({name for inside, name, training in calls if training and not inside})
    assert not outside, f"modules in training mode outside train() (rollouts): {outside}"
    targets = sorted({name for _, name, training in calls if training and _is_target(name)})
    assert not targets, f"target networks in training mode: {targets}"
    trained = {name for inside, name, training in calls if inside and training}
    online_norms = {
        name
        for name, module in policy.named_modules()
        if isinstance(module, nn.modules.batchnorm._BatchNorm) and not _is_target(name)
    }
    assert online_norms <= trained, f"batch norms never run in training mode by train(): {sorted(online_norms - trained)}"
    stats_after = _norm_stats(policy)
    unchanged = sorted(
        name for name in online_norms if th.equal(stats_before[name]["running_mean"], stats_after[name]["running_mean"])
    )
    assert not unchanged, f"batch-norm statistics unchanged by learn(): {unchanged}"

    # after learn, predict is back in eval mode
    _assert_eval_predict(model, calls)
