"""
Tests of :class:`sb3_robust.common.callbacks.DivergenceGuard`: it stops a run with a :class:`DivergenceError` naming
what became non-finite (a reward, an observation or one key of it, a terminal observation, the policy's action, a
logged loss, a parameter), with the step and the env, for off- and on-policy algorithms of SB3 and of sb3_robust;
a healthy run with it is bitwise the same as without it; bad arguments are refused naming the parameter.

The faults are injected by small wrappers at a known env step, so every message is asserted exactly where it can be.
"""

from __future__ import annotations

import pickle
import warnings
from collections.abc import Callable
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import A2C, DQN, PPO, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EveryNTimesteps
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_robust import (
    AEAP,
    ActionRobustDDPG,
    CVaRActorCritic,
    CVaRReinforce,
    DivergenceError,
    DivergenceGuard,
    GamidTD3,
    RobustDQN,
)
from sb3_robust.common.callbacks import DivergenceGuardMixin

NAN, INF = float("nan"), float("inf")
#: tiny off-policy settings (tests/test_algorithms.py's TINY_OFF_POLICY, an earlier warm-up: faults come after training)
TINY_OFF_POLICY: dict[str, Any] = dict(learning_starts=50, batch_size=32, policy_kwargs=dict(net_arch=[16]))
CVAR_KWARGS: dict[str, Any] = dict(
    constraint="cvar", threshold=-30.0, lagrange_init=1.0, n_episodes_per_update=2, policy_kwargs=dict(net_arch=[16])
)
#: id → (algorithm, env id, tiny kwargs): SB3's and ours, off- and on-policy, Box and Discrete actions
ALGOS: dict[str, tuple[type[BaseAlgorithm], str, dict[str, Any]]] = {
    "td3": (TD3, "Pendulum-v1", TINY_OFF_POLICY),
    "ar_ddpg": (ActionRobustDDPG, "Pendulum-v1", TINY_OFF_POLICY),
    "dqn": (DQN, "CartPole-v1", TINY_OFF_POLICY),
    "robust_dqn": (RobustDQN, "CartPole-v1", dict(loss_alpha=1.0, **TINY_OFF_POLICY)),
    "ppo": (PPO, "CartPole-v1", dict(n_steps=32, batch_size=32, n_epochs=2, policy_kwargs=dict(net_arch=[16]))),
    "cvar_reinforce": (CVaRReinforce, "CartPole-v1", CVAR_KWARGS),
    "gamid_td3": (GamidTD3, "Pendulum-v1", TINY_OFF_POLICY),
    "aeap": (AEAP, "Pendulum-v1", TINY_OFF_POLICY),
    "cvar_actor_critic": (CVaRActorCritic, "CartPole-v1", dict(threshold=-30.0, n_steps=8, policy_kwargs=dict(net_arch=[16]))),
}
#: the algorithms of sb3_robust, whose learn() runs a guard by default
OURS = ["ar_ddpg", "robust_dqn", "cvar_reinforce", "gamid_td3", "aeap", "cvar_actor_critic"]


# ------------------------------------------------------------------------------------------------------ wrappers


class BadReward(gym.Wrapper):
    """Returns ``value`` as the reward of the env's ``at``-th step (counted across episodes)."""

    def __init__(self, env: gym.Env, at: int, value: float = NAN) -> None:
        super().__init__(env)
        self.at, self.value, self.steps = at, value, 0

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        return obs, self.value if self.steps == self.at else reward, terminated, truncated, info


class BadObservation(gym.Wrapper):
    """Puts ``value`` into element 0 of the observation (of its ``key`` for a Dict) at the env's ``at``-th step;
    ``terminate``: that step also ends the episode (the bad observation is then the terminal one)."""

    def __init__(self, env: gym.Env, at: int, value: float = NAN, key: str | None = None, terminate: bool = False) -> None:
        super().__init__(env)
        self.at, self.value, self.key, self.terminate, self.steps = at, value, key, terminate, 0

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        if self.steps == self.at:
            target = obs if self.key is None else obs[self.key]
            target[0] = self.value
            terminated = terminated or self.terminate
        return obs, reward, terminated, truncated, info


class DictPendulum(gym.ObservationWrapper):
    """Pendulum's observation as a Dict: ``angle`` (cos, sin), ``velocity``, and an integer ``steps`` key."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = spaces.Dict(
            {
                "angle": spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32),
                "velocity": spaces.Box(-8.0, 8.0, shape=(1,), dtype=np.float32),
                "steps": spaces.Box(0, 1000, shape=(1,), dtype=np.int64),
            }
        )
        self.steps = 0

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        self.steps = 0
        return super().reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        self.steps += 1
        return super().step(action)

    def observation(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        return {"angle": observation[:2].copy(), "velocity": observation[2:].copy(), "steps": np.array([self.steps])}


class AtStep(BaseCallback):
    """Calls ``action(model)`` once, at the step where ``num_timesteps`` reaches ``at``."""

    def __init__(self, at: int, action: Callable[[BaseAlgorithm], None]) -> None:
        super().__init__()
        self.at, self.action = at, action

    def _on_step(self) -> bool:
        if self.num_timesteps == self.at:
            self.action(self.model)
        return True


# ------------------------------------------------------------------------------------------------------- helpers


def _vec_env(env_id: str, *wrappers: Callable[[gym.Env], gym.Env] | None) -> DummyVecEnv:
    """One env per entry of ``wrappers`` (``None``: the plain env; no entry: one plain env), seeded."""

    def make(wrapper: Callable[[gym.Env], gym.Env] | None) -> Callable[[], gym.Env]:
        return lambda: gym.make(env_id) if wrapper is None else wrapper(gym.make(env_id))

    env = DummyVecEnv([make(wrapper) for wrapper in wrappers or (None,)])
    env.seed(0)
    return env


def _model(algo: str, env: Any, **overrides: Any) -> BaseAlgorithm:
    cls, _, kwargs = ALGOS[algo]
    policy = "MultiInputPolicy" if isinstance(getattr(env, "observation_space", None), spaces.Dict) else "MlpPolicy"
    return cls(policy, env, seed=0, **{**kwargs, **overrides})


def _learn_until_error(model: BaseAlgorithm, steps: int, guard: BaseCallback | None = None) -> DivergenceError:
    with pytest.raises(DivergenceError) as info:
        model.learn(steps, callback=guard or DivergenceGuard())
    return info.value


# ---------------------------------------------------------------------------------------------------- env inputs


@pytest.mark.parametrize("algo", list(ALGOS))
def test_nan_reward_is_named(algo):
    """Every algorithm, after training has started (step 70 > learning_starts; PPO and CVaRReinforce have updated)."""
    env_id = ALGOS[algo][1]
    error = _learn_until_error(_model(algo, _vec_env(env_id, lambda env: BadReward(env, at=70))), 200)
    assert str(error).startswith("reward from env 0 at step 70 is nan: the environment (or a wrapper) returned it")
    assert (error.quantity, error.step, error.env_index, error.key) == ("reward", 70, 0, None)
    assert np.isnan(error.value)
    assert isinstance(error, FloatingPointError)


@pytest.mark.parametrize("algo", ["td3", "cvar_reinforce", "ppo"])
def test_several_envs_name_the_env(algo):
    """n_envs=2, the fault in env 1 only: env 1 is named, at num_timesteps = 2 × its step."""
    env_id = ALGOS[algo][1]
    error = _learn_until_error(_model(algo, _vec_env(env_id, None, lambda env: BadReward(env, at=40, value=-INF))), 200)
    assert str(error).startswith("reward from env 1 at step 80 is -inf")
    assert (error.env_index, error.step) == (1, 80)
    error = _learn_until_error(_model(algo, _vec_env(env_id, None, lambda env: BadObservation(env, at=30, value=INF))), 200)
    assert str(error).startswith("observation from env 1 at step 60 is inf")


@pytest.mark.parametrize("value", [NAN, INF])
@pytest.mark.parametrize("algo", ["td3", "ppo", "robust_dqn"])
def test_non_finite_observation_is_named(algo, value):
    env_id = ALGOS[algo][1]
    n_values = 3 if env_id == "Pendulum-v1" else 4
    error = _learn_until_error(_model(algo, _vec_env(env_id, lambda env: BadObservation(env, at=60, value=value))), 200)
    assert str(error) == (
        f"observation from env 0 at step 60 is {value!r} (1 of {n_values} values, the first at index 0): "
        "the environment (or a wrapper) returned it; stopped before training on it"
    )
    assert error.quantity == "observation"


@pytest.mark.parametrize(("key", "value"), [("velocity", NAN), ("angle", -INF)])
def test_dict_observation_names_the_key(key, value):
    env = _vec_env("Pendulum-v1", lambda env: BadObservation(DictPendulum(env), at=60, value=value, key=key))
    error = _learn_until_error(_model("td3", env), 200)
    assert str(error).startswith(f"observation[{key!r}] from env 0 at step 60 is {value!r}")
    assert (error.key, error.env_index) == (key, 0)


def test_terminal_observation_is_named():
    """The bad observation ends its episode: the VecEnv returns the reset observation, the bad one is in infos."""
    env = _vec_env("Pendulum-v1", lambda env: BadObservation(env, at=30, terminate=True))
    error = _learn_until_error(_model("td3", env), 200)
    assert str(error).startswith("terminal observation from env 0 at step 30 is nan")


def test_first_observation_is_checked():
    model = _model("td3", _vec_env("Pendulum-v1"))
    model.learn(5)
    model._last_obs[0, 1] = NAN  # the observation a continued learn() starts from
    with pytest.raises(DivergenceError) as info:
        model.learn(5, callback=DivergenceGuard(), reset_num_timesteps=False)
    assert str(info.value).startswith("observation from env 0 at the start of training (step 5) is nan (1 of 3 values")


@pytest.mark.filterwarnings("ignore:.*WARN:")  # gymnasium's env checker on the NaN step
def test_a_diverged_policy_is_blamed_not_the_env():
    """A NaN actor sends a NaN action (learning_starts=0: no random warm-up), the env answers NaN: the action is named."""
    model = _model("td3", _vec_env("Pendulum-v1"), learning_starts=0)
    with th.no_grad():
        model.policy.actor.mu[0].bias[3] = NAN
    error = _learn_until_error(model, 50, DivergenceGuard(param_check_freq=0))
    assert str(error).startswith("action sent to env 0 at step 1 is nan (and the env returned a nan reward)")
    assert "the policy diverged, not the env; first non-finite parameter: actor.mu.0.bias" in str(error)
    assert error.quantity == "action"


def test_checks_can_be_turned_off():
    """Everything off: the NaN reward goes through (what SB3 does without the guard)."""
    model = _model("td3", _vec_env("Pendulum-v1", lambda env: BadReward(env, at=60)))
    model.learn(100, callback=DivergenceGuard(check_inputs=False, check_losses=False, param_check_freq=0))
    assert model.num_timesteps == 100
    assert not all(th.isfinite(p).all() for p in model.policy.critic.parameters())  # trained on the NaN


def test_missing_locals_warn():
    """An algorithm whose collect_rollouts passes no new_obs/rewards: one warning, then the inputs are skipped."""
    model = _model("td3", _vec_env("Pendulum-v1"))
    guard = DivergenceGuard(param_check_freq=0)
    guard.init_callback(model)
    guard.on_training_start({}, {})
    guard.update_locals({"dones": np.zeros(1, dtype=bool)})
    with pytest.warns(UserWarning, match="TD3.collect_rollouts does not pass new_obs and rewards"):
        assert guard.on_step()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no second warning
        assert guard.on_step()


# -------------------------------------------------------------------------------------------------------- losses


@pytest.mark.parametrize("algo", ["td3", "ar_ddpg"])
def test_exploding_learning_rate_names_the_loss(algo):
    """learning_rate=1e10: after two updates (steps 101, 102) the critic loss is inf, the actor loss nan."""
    model = _model(algo, _vec_env("Pendulum-v1"), learning_rate=1e10, learning_starts=100)
    error = _learn_until_error(model, 300)
    assert str(error) == (
        "train/critic_loss became inf at step 102 (update 2, also non-finite: train/actor_loss=nan): "
        "the learning rate (1e+10, train/learning_rate) may be too high"
    )
    assert (error.quantity, error.value, error.step) == ("train/critic_loss", INF, 102)


def test_losses_are_checked_at_the_end_of_training():
    """learn(102) ends on the update that made the loss inf: only the end-of-training check can see it."""
    model = _model("td3", _vec_env("Pendulum-v1"), learning_rate=1e10, learning_starts=100)
    error = _learn_until_error(model, 102, DivergenceGuard(param_check_freq=0))
    assert str(error).startswith("train/critic_loss became inf at step 102")


def test_exploding_learning_rate_on_policy():
    """CVaRReinforce on Pendulum (one 200-step episode per update): the second update's loss is nan; its learning
    rate is the decayed step size it recorded."""
    model = CVaRReinforce(
        "MlpPolicy",
        "Pendulum-v1",
        learning_rate=1e10,
        constraint="var",
        threshold=1000.0,
        n_episodes_per_update=1,
        policy_kwargs=dict(net_arch=[16]),
        seed=0,
    )
    error = _learn_until_error(model, 600)
    assert str(error).startswith("train/policy_loss became nan at step 400 (update 2")
    assert str(error).endswith("train/learning_rate) may be too high")
    assert "the learning rate (6.8302e+09" in str(error)


def test_exploding_learning_rate_a2c():
    """SB3's A2C (on-policy, n_steps 8): its policy's log std is the first value to blow up."""
    model = A2C("MlpPolicy", "Pendulum-v1", learning_rate=1e10, n_steps=8, policy_kwargs=dict(net_arch=[16]), seed=0)
    error = _learn_until_error(model, 64)
    assert str(error).startswith("train/std became inf at step 8 (update 1)")


# ---------------------------------------------------------------------------------------------------- parameters


def _poison_critic(model: BaseAlgorithm) -> None:
    with th.no_grad():
        model.policy.critic.qf0[0].bias[2] = NAN


def test_parameter_scan_names_the_parameter():
    """A critic bias set to nan at step 30 (no training: learning_starts 1000) is found by the scan at step 50."""
    model = _model("td3", _vec_env("Pendulum-v1"), learning_starts=1000)
    guard = CallbackList([AtStep(30, _poison_critic), DivergenceGuard(param_check_freq=50)])
    error = _learn_until_error(model, 200, guard)
    assert str(error).startswith("parameter critic.qf0.0.bias of the policy is nan at step 50 (1 of ")
    assert "tensors non-finite): the last update diverged, the learning rate (0.001, lr_schedule) may be too high" in str(
        error
    )
    assert (error.quantity, error.step) == ("critic.qf0.0.bias", 50)


def test_parameter_scan_at_the_start_and_off():
    model = _model("td3", _vec_env("Pendulum-v1"), learning_starts=1000)
    _poison_critic(model)
    error = _learn_until_error(model, 100)
    assert str(error).startswith("parameter critic.qf0.0.bias of the policy is nan at step 0")
    model.learn(100, callback=DivergenceGuard(param_check_freq=0))  # the critic is not used before learning_starts


# ---------------------------------------------------------------------------------------------- healthy runs


def _train(algo: str, steps: int, callback: BaseCallback | None, dict_obs: bool) -> tuple[dict, dict[str, th.Tensor]]:
    """The seeded model's initial and trained policy state (no guard at all when ``callback`` is None)."""
    model = _model(algo, _vec_env(ALGOS[algo][1], DictPendulum if dict_obs else None))
    model.divergence_guard = False  # sb3_robust's algorithms run one by default
    initial = {key: value.clone() for key, value in model.policy.state_dict().items()}
    model.learn(steps, callback=callback)
    return initial, model.policy.state_dict()


@pytest.mark.parametrize(("algo", "dict_obs"), [("td3", False), ("td3", True), ("ppo", False), ("cvar_reinforce", False)])
def test_guard_does_not_change_training(algo, dict_obs):
    """Bitwise the same policy with and without the guard (every check on, the parameters scanned every step)."""
    initial, without = _train(algo, 150, None, dict_obs)
    _, with_guard = _train(algo, 150, DivergenceGuard(param_check_freq=1), dict_obs)
    assert without.keys() == with_guard.keys()
    assert [key for key in without if not th.equal(without[key], with_guard[key])] == []
    assert any(not th.equal(initial[key], without[key]) for key in without)  # it trained


def test_verbose_output(capsys):
    model = _model("dqn", _vec_env("CartPole-v1"))
    model.learn(20, callback=DivergenceGuard(param_check_freq=10, verbose=2))
    out = capsys.readouterr().out
    assert "DivergenceGuard: checking env inputs, train/ losses, the policy's parameters every 10 steps" in out
    assert "DivergenceGuard: parameters at step 10: finite" in out


# -------------------------------------------------------------------------------------------- the error, the args


def test_error_pickles_with_its_fields():
    error = DivergenceError("reward from env 1 at step 7 is nan", "reward", NAN, 7, env_index=1, key=None)
    copy = pickle.loads(pickle.dumps(error))
    assert (str(copy), copy.quantity, copy.step, copy.env_index, copy.key) == (str(error), "reward", 7, 1, None)


@pytest.mark.parametrize(
    ("kwargs", "exception", "message"),
    [
        (dict(param_check_freq=-1), ValueError, "param_check_freq must be in [0, inf), got -1"),
        (dict(param_check_freq=1.5), TypeError, "param_check_freq must be an int, got 1.5"),
        (dict(param_check_freq=True), TypeError, "param_check_freq must be an int, got True"),
        (dict(check_inputs="yes"), TypeError, "check_inputs must be a bool, got 'yes'"),
        (dict(check_losses=1), TypeError, "check_losses must be a bool, got 1"),
        (dict(verbose=-1), ValueError, "verbose must be in [0, inf), got -1"),
    ],
)
def test_bad_arguments(kwargs, exception, message):
    with pytest.raises(exception) as info:
        DivergenceGuard(**kwargs)
    assert str(info.value) == message


def test_numpy_arguments_are_accepted():
    guard = DivergenceGuard(check_inputs=np.bool_(False), param_check_freq=np.int64(10))
    assert (guard.check_inputs, guard.param_check_freq) == (False, 10)
    assert type(guard.check_inputs) is bool and type(guard.param_check_freq) is int


# ------------------------------------------------------------------------------------------- on by default


@pytest.mark.parametrize("algo", OURS)
def test_guard_is_on_by_default(algo):
    """Plain ``learn()``, no callback: every sb3_robust algorithm stops on the NaN reward, naming it, after it has
    trained (step 70) and before it trains on the NaN: every parameter of its policy is finite."""
    model = _model(algo, _vec_env(ALGOS[algo][1], lambda env: BadReward(env, at=70)))
    assert isinstance(model, DivergenceGuardMixin) and model.divergence_guard is True
    initial = {name: param.detach().clone() for name, param in model.policy.named_parameters()}
    with pytest.raises(DivergenceError, match=r"^reward from env 0 at step 70 is nan: the environment"):
        model.learn(200)
    assert model.num_timesteps == 70
    parameters = dict(model.policy.named_parameters())
    assert any(not th.equal(initial[name], param) for name, param in parameters.items())  # it trained before the stop
    assert [name for name, param in parameters.items() if not th.isfinite(param).all()] == []


@pytest.mark.parametrize("algo", ["ar_ddpg", "robust_dqn"])
def test_guard_off_trains_on_nan_and_the_setting_is_saved(algo, tmp_path):
    """``model.divergence_guard = False``: SB3's behaviour (the NaN reaches the weights); save/load keeps the setting."""
    model = _model(algo, _vec_env(ALGOS[algo][1], lambda env: BadReward(env, at=60)))
    model.divergence_guard = False
    model.learn(100)
    assert model.num_timesteps == 100
    assert not all(th.isfinite(p).all() for p in model.policy.parameters())
    model.save(tmp_path / "model.zip")
    assert type(model).load(tmp_path / "model.zip").divergence_guard is False


def test_a_given_guard_replaces_the_default():
    """A guard among the callbacks (here one that checks nothing, inside EveryNTimesteps) is the only guard."""
    model = _model("ar_ddpg", _vec_env("Pendulum-v1", lambda env: BadReward(env, at=60)))
    quiet = DivergenceGuard(check_inputs=False, check_losses=False, param_check_freq=0)
    model.learn(100, callback=[EveryNTimesteps(1, quiet)])
    assert model.num_timesteps == 100  # the default guard would have stopped at step 60


@pytest.mark.parametrize(
    "callback",
    [None, [], lambda locals_, globals_: True, CallbackList([]), [AtStep(5, lambda model: None)]],
    ids=["none", "empty list", "function", "callback list", "list"],
)
def test_default_guard_joins_any_callback(callback):
    model = _model("gamid_td3", _vec_env("Pendulum-v1"))
    built = model._init_callback(callback)
    assert isinstance(built, CallbackList)
    assert sum(isinstance(item, DivergenceGuard) for item in built.callbacks) == 1


def test_bad_divergence_guard_setting_is_refused_before_training(monkeypatch):
    model = _model("ar_ddpg", _vec_env("Pendulum-v1"))
    monkeypatch.setattr(type(model), "collect_rollouts", lambda *args, **kwargs: pytest.fail("training started"))
    model.divergence_guard = "off"
    with pytest.raises(TypeError, match=r"divergence_guard must be a bool, got 'off'"):
        model.learn(100)
