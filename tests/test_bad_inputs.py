"""
Hostile input, in one table per entry point: the constructor, ``load()`` overrides, model files, wrappers, envs, the
evaluator and the CLI. Each row asserts the exception type and that the message names the parameter (or the file);
none reaches training.

The tables that need an algorithm's or a tool's own fixtures live beside that algorithm's or tool's tests: float32
bounds trained at each bound and ``load()`` overrides that must take effect (``test_cvar_reinforce.py``,
``test_cvar_actor_critic.py``, ``test_ar_ddpg.py``, ``test_robust_dqn.py``, ``test_gamid_td3.py``, ``test_aeap.py``,
``test_losses.py``), actions and parameter axes of the envs and wrappers (``test_double_integrator.py``,
``test_random_barrier.py``, ``test_wrappers.py``, ``test_parameters.py``), reports and the ``robustness`` command
(``test_robustness.py``, ``test_robustness_cli.py``), the demo's command line (``test_demo.py``),
``train``/``tune``/``enjoy`` errors as one line (``test_zoo.py``, ``test_resume.py``, ``test_tuning.py``), NaN caught
by default (``test_divergence_guard.py``) and what killed saves leave (``test_files.py``).

A rule that one table of checks applies to several algorithms (SB3's arguments) is tested in full on one algorithm,
and on each other algorithm by one row that proves it runs the table.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise

from sb3_robust import AEAP, ActionRobustDDPG, CVaRReinforce, GamidTD3

ENV_ID = "Pendulum-v1"
TINY: dict[str, Any] = dict(learning_starts=50, batch_size=16, buffer_size=1_000, policy_kwargs=dict(net_arch=[8]))

NAN = float("nan")

#: a row: (constructor or load() keyword arguments, the exception, text the message must contain)
Case = tuple[dict[str, Any], type[Exception], str]

# (kwargs, exception, text the message must contain: the parameter's name). SB3's off-policy arguments: one table
# (OFF_POLICY_CHECKS) that every off-policy algorithm runs, so every rule is tested on ActionRobustDDPG (one row per
# rule and boundary: below, at, above, wrong type) and each other algorithm gets one row (SHARED_PROBE) proving that
# it runs the table.
SHARED_CASES: list[Case] = [
    (dict(learning_rate=-1e-3), ValueError, "learning_rate"),
    (dict(learning_rate="1e-3"), TypeError, "learning_rate"),
    (dict(learning_rate=NAN), ValueError, "learning_rate"),
    (dict(buffer_size=0), ValueError, "buffer_size"),
    (dict(buffer_size="big"), TypeError, "buffer_size"),
    (dict(learning_starts=-1), ValueError, "learning_starts"),
    (dict(learning_starts=10.5), TypeError, "learning_starts"),
    (dict(batch_size=0), ValueError, "batch_size"),
    (dict(batch_size=2.5), TypeError, "batch_size"),
    (dict(tau=0.0), ValueError, "tau"),
    (dict(tau=2.0), ValueError, "tau"),
    (dict(tau=NAN), ValueError, "tau"),
    (dict(gamma=1.5), ValueError, "gamma"),
    (dict(gamma=-1.0), ValueError, "gamma"),
    (dict(gamma=NAN), ValueError, "gamma"),
    (dict(gamma=True), TypeError, "gamma"),
    (dict(train_freq=0), ValueError, "train_freq"),
    (dict(train_freq=(1, "epoch")), ValueError, "train_freq"),
    (dict(train_freq="1"), TypeError, "train_freq"),
    (dict(gradient_steps=0), ValueError, "gradient_steps"),
    (dict(gradient_steps=-2), ValueError, "gradient_steps"),
    (dict(action_noise=0.1), TypeError, "action_noise"),
    (dict(optimize_memory_usage="no"), TypeError, "optimize_memory_usage"),
    (dict(n_steps=0), ValueError, "n_steps"),
    (dict(policy_kwargs=dict(n_critics=0)), ValueError, "n_critics"),
    (dict(policy_kwargs="dict(net_arch=[8])"), TypeError, "policy_kwargs"),
    (dict(policy_kwargs=dict(net_arch=[0])), ValueError, r"net_arch'\]\[0\] must be in \[1, inf\), got 0"),
    (dict(policy_kwargs=dict(net_arch=dict(pi=[8], qf=[8, -1]))), ValueError, r"\['qf'\]\[1\]"),
    (dict(policy_kwargs=dict(net_arch="64,64")), TypeError, "net_arch"),
    (dict(policy_kwargs=dict(net_arch=[8.5])), TypeError, "net_arch"),
    (dict(verbose=-1), ValueError, "verbose"),
    (dict(seed=-1), ValueError, "seed"),
    (dict(seed=1.5), TypeError, "seed"),
    (dict(seed=2**32), ValueError, "seed"),
    (dict(replay_buffer_class=int), TypeError, "replay_buffer_class"),
    (dict(replay_buffer_kwargs=[("n_sampled_goal", 4)]), TypeError, "replay_buffer_kwargs"),
    (dict(tensorboard_log=3), TypeError, "tensorboard_log"),
]
#: a value SB3 itself lets pass and only the shared table refuses
SHARED_PROBE: Case = (dict(batch_size=0), ValueError, "batch_size")
#: TD3's arguments and the ensemble's size, shared by GamidTD3 and AEAP (EnsembleTD3): every row on GamidTD3, and
#: on AEAP one row per mechanism (TD3's table, the ensemble's size)
TD3_CASES: list[Case] = [
    (dict(policy_delay=0), ValueError, "policy_delay"),
    (dict(policy_delay=1.5), TypeError, "policy_delay"),
    (dict(target_policy_noise=-0.1), ValueError, "target_policy_noise"),
    (dict(target_noise_clip=NAN), ValueError, "target_noise_clip"),
    (dict(stats_window_size=0), ValueError, "stats_window_size"),
    (dict(policy_kwargs=dict(n_actors=0)), ValueError, "n_actors"),
    (dict(policy_kwargs=dict(n_actors=2.0)), TypeError, "n_actors"),
    (dict(n_actors=0), ValueError, "n_actors"),
    (dict(n_actors="3"), TypeError, "n_actors"),
    (dict(n_actors=2, policy_kwargs=dict(n_actors=3)), ValueError, "n_actors"),
]
#: each algorithm's own arguments
OWN_CASES: dict[type, list[Case]] = {
    ActionRobustDDPG: [
        (dict(mixture="adversarial"), ValueError, "mixture"),
        (dict(mixture=None), ValueError, "mixture"),
        (dict(mixture=["noisy"]), ValueError, "mixture"),
        (dict(mixture=np.array(["noisy", "probabilistic"])), ValueError, "mixture"),
        (dict(alpha=NAN), ValueError, "alpha"),
        (dict(alpha=-0.1), ValueError, "alpha"),
        (dict(alpha=1.5), ValueError, "alpha"),
        (dict(alpha="0.1"), TypeError, "alpha"),
        (dict(alpha=True), TypeError, "alpha"),
        (dict(alpha=10**400), ValueError, "alpha"),
        (dict(n_actor_steps=0), ValueError, "n_actor_steps"),
        (dict(n_actor_steps=2.5), TypeError, "n_actor_steps"),
        (dict(n_actor_steps=True), TypeError, "n_actor_steps"),
        (dict(flip_schedule="yes"), TypeError, "flip_schedule"),
        (dict(other_player="both"), ValueError, "other_player"),
        (dict(behaviour="adversary"), ValueError, "behaviour"),
        (dict(robust_updates=1), TypeError, "robust_updates"),
        (dict(actor_learning_rate=-1.0), ValueError, "actor_learning_rate"),
        (dict(actor_learning_rate=NAN), ValueError, "actor_learning_rate"),
    ],
    GamidTD3: [
        *TD3_CASES,
        (dict(temperature_initial=1.0), ValueError, "temperature_initial"),
        (dict(temperature_initial=-0.1), ValueError, "temperature_initial"),
        (dict(temperature_final=NAN), ValueError, "temperature_final"),
        (dict(temperature_final="0.01"), TypeError, "temperature_final"),
        (dict(temperature_fraction=0.0), ValueError, "temperature_fraction"),
        (dict(temperature_fraction=1.5), ValueError, "temperature_fraction"),
        (dict(random_actor_prob=1.5), ValueError, "random_actor_prob"),
        (dict(random_actor_prob=True), TypeError, "random_actor_prob"),
        (dict(mixture_std=0.0), ValueError, "mixture_std"),
        (dict(mixture_std=float("inf")), ValueError, "mixture_std"),
    ],
    AEAP: [
        (dict(policy_delay=0), ValueError, "policy_delay"),
        (dict(n_actors=0), ValueError, "n_actors"),
        (dict(preset="medium"), ValueError, "preset"),
        (dict(preset=None), ValueError, "preset"),
        (dict(pruning="all"), ValueError, "pruning"),
        (dict(pruning=True), ValueError, "pruning"),
        (dict(performance_threshold=1.2), ValueError, "performance_threshold"),
        (dict(performance_threshold=NAN), ValueError, "performance_threshold"),
        (dict(distance_coef=-1.0), ValueError, "distance_coef"),
        (dict(distance_coef="1.5"), TypeError, "distance_coef"),
        (dict(prune_interval=0), ValueError, "prune_interval"),
        (dict(prune_interval=100.0), TypeError, "prune_interval"),
        (dict(prune_batch_size=0), ValueError, "prune_batch_size"),
        (dict(target_actor="best"), ValueError, "target_actor"),
        (dict(resample_actor="never"), ValueError, "resample_actor"),
    ],
}
#: the on-policy CVaRReinforce: SB3's arguments it shares, then its own (a threshold is given unless tested)
CVAR_CASES: list[Case] = [
    (dict(learning_rate=float("inf")), ValueError, "learning_rate"),
    (dict(learning_rate="1e-3"), TypeError, "learning_rate"),
    (dict(gamma=1.5), ValueError, "gamma"),
    (dict(gamma=NAN), ValueError, "gamma"),
    (dict(verbose=-1), ValueError, "verbose"),
    (dict(seed=1.5), TypeError, "seed"),
    (dict(policy_kwargs="dict(net_arch=[8])"), TypeError, "policy_kwargs"),
    (dict(policy_kwargs=dict(net_arch=[0])), ValueError, r"net_arch'\]\[0\]"),
    (dict(tensorboard_log=3), TypeError, "tensorboard_log"),
    (dict(stats_window_size=0), ValueError, "stats_window_size"),
    (dict(n_episodes_per_update=0), ValueError, "n_episodes_per_update"),
    (dict(n_episodes_per_update=1, baseline=True), ValueError, "n_episodes_per_update"),
    (dict(n_episodes_per_update=10.0), TypeError, "n_episodes_per_update"),
    (dict(max_grad_norm=0.0), ValueError, "max_grad_norm"),
    (dict(constraint="expectation"), ValueError, "constraint"),
    (dict(constraint=["cvar"]), ValueError, "constraint"),
    (dict(threshold=None), ValueError, "threshold"),
    (dict(threshold=NAN), ValueError, "threshold"),
    (dict(threshold="-300"), TypeError, "threshold"),
    (dict(confidence=1.0), ValueError, "confidence"),
    (dict(confidence=0.0), ValueError, "confidence"),
    (dict(confidence=True), TypeError, "confidence"),
    (dict(cost_info_key=""), ValueError, "cost_info_key"),
    (dict(cost_info_key=3), TypeError, "cost_info_key"),
    (dict(reward_scale=0.0), ValueError, "reward_scale"),
    (dict(reward_scale=float("inf")), ValueError, "reward_scale"),
    (dict(lagrange_init=-1.0), ValueError, "lagrange_init"),
    (dict(lagrange_init=200.0, lagrange_max=100.0), ValueError, "lagrange_init"),
    (dict(lagrange_max=-1.0), ValueError, "lagrange_max"),
    (dict(lagrange_lr=-0.1), ValueError, "lagrange_lr"),
    (dict(var_lr=NAN), ValueError, "var_lr"),
    (dict(var_init=float("inf")), ValueError, "var_init"),
    (dict(var_bounds=(5.0, 1.0)), ValueError, "var_bounds"),
    (dict(var_bounds="0:10"), TypeError, "var_bounds"),
    (dict(var_init=20.0, var_bounds=(0.0, 10.0)), ValueError, "var_init"),
    (dict(step_size_exponents=(0.55, 0.65, 0.51)), ValueError, "step_size_exponents"),
    (dict(step_size_exponents=(1.2, 0.65, 0.51)), ValueError, "step_size_exponents"),
    (dict(step_size_exponents=(0.65, 0.55, 0.5)), ValueError, "step_size_exponents"),
    (dict(step_size_offset=0), ValueError, "step_size_offset"),
    (dict(policy_bound=-1.0), ValueError, "policy_bound"),
    (dict(baseline="yes"), TypeError, "baseline"),
]
OWN_CASES[CVaRReinforce] = [({"threshold": -300.0, **kwargs}, error, match) for kwargs, error, match in CVAR_CASES]
CONSTRUCTOR_CASES = (
    [(ActionRobustDDPG, *case) for case in [*SHARED_CASES, *OWN_CASES[ActionRobustDDPG]]]
    + [(algo, *case) for algo in (GamidTD3, AEAP) for case in [SHARED_PROBE, *OWN_CASES[algo]]]
    + [(CVaRReinforce, *case) for case in OWN_CASES[CVaRReinforce]]
)


def _case_id(case: tuple) -> str:
    algo, kwargs, error, _ = case
    return f"{algo.__name__}-{error.__name__}-" + ",".join(f"{key}={value!r}" for key, value in kwargs.items())


@pytest.mark.parametrize("algo, kwargs, error, match", CONSTRUCTOR_CASES, ids=[_case_id(c) for c in CONSTRUCTOR_CASES])
def test_constructor(algo: type, kwargs: dict[str, Any], error: type[Exception], match: str) -> None:
    # The check comes before any network is built (the policy is never constructed)
    with pytest.raises(error, match=match):
        algo("MlpPolicy", "CartPole-v1" if algo is CVaRReinforce else "Pendulum-v1", **kwargs)


#: load() re-runs the shared table on the saved values and the overrides, and refuses an unknown override: every
#: row on ActionRobustDDPG, and on GamidTD3 and AEAP one row per mechanism (SHARED_LOAD_PROBES)
SHARED_LOAD_CASES: list[Case] = [
    (dict(batch_size=0), ValueError, "batch_size"),
    (dict(buffer_size=0), ValueError, "buffer_size"),
    (dict(tau=0.0), ValueError, "tau"),
    (dict(gamma=1.5), ValueError, "gamma"),
    (dict(learning_starts=-5), ValueError, "learning_starts"),
    (dict(gradient_steps=0), ValueError, "gradient_steps"),
    (dict(train_freq=0), ValueError, "train_freq"),
    (dict(learning_rate=-1.0), ValueError, "learning_rate"),
    (dict(action_noise="normal"), TypeError, "action_noise"),
    (dict(alpah=0.3), TypeError, "alpah"),  # a typo: SB3 alone would set an unused attribute
    (dict(replay_buffer_class=int), TypeError, "replay_buffer_class"),
]
SHARED_LOAD_PROBES: list[Case] = [
    (dict(batch_size=0), ValueError, "batch_size"),
    (dict(alpah=0.3), TypeError, "alpah"),
]
#: each algorithm's own table re-run by load() (one row: every rule of the table is in CONSTRUCTOR_CASES), and what
#: only load() can get wrong: an argument fixed by the saved networks or by the algorithm, another algorithm's
#: argument, a value that contradicts the saved ones, an attribute stored under another name, a numpy scalar
OWN_LOAD_CASES: dict[type, list[Case]] = {
    ActionRobustDDPG: [
        (dict(alpha=NAN), ValueError, "alpha"),
        (dict(policy_delay=5), TypeError, "policy_delay"),  # TD3's, fixed to 1 by ActionRobustDDPG
    ],
    GamidTD3: [
        (dict(n_actors=5), ValueError, "n_actors"),  # fixed by the saved networks
        (dict(policy_delay=0), ValueError, "policy_delay"),  # TD3's table
        (dict(stats_window_size=0), ValueError, "stats_window_size"),  # stored as _stats_window_size
        (dict(temperature_final=2.0), ValueError, "temperature_final"),
        (dict(preset="aggressive"), TypeError, "preset"),  # AEAP's
    ],
    AEAP: [
        (dict(n_actors=0), ValueError, "n_actors"),
        (dict(target_noise_clip=-1.0), ValueError, "target_noise_clip"),  # TD3's table
        (dict(pruning="some"), ValueError, "pruning"),
        (dict(performance_threshold=np.float64(-0.1)), ValueError, "performance_threshold"),
        (dict(mixture_std=0.1), TypeError, "mixture_std"),  # GamidTD3's
    ],
}
OWN_LOAD_CASES[CVaRReinforce] = [
    (dict(learning_rate=-1.0), ValueError, "learning_rate"),  # SB3's arguments
    (dict(constraint="mean"), ValueError, "constraint"),
    (dict(threshold=None), ValueError, "threshold"),  # the saved model has a CVaR constraint
    (dict(step_size_exponents=(0.5, 0.5, 0.5)), ValueError, "step_size_exponents"),  # the timescales' order
    (dict(batch_size=64), TypeError, "batch_size"),  # an off-policy argument: not CVaRReinforce's
    (dict(alpah=0.3), TypeError, "alpah"),
]
LOAD_CASES = [
    (algo, *case)
    for algo, shared in (
        (ActionRobustDDPG, SHARED_LOAD_CASES),
        (GamidTD3, SHARED_LOAD_PROBES),
        (AEAP, SHARED_LOAD_PROBES),
        (CVaRReinforce, []),
    )
    for case in [*shared, *OWN_LOAD_CASES[algo]]
]
#: what each algorithm's saved model is built with, besides the env and a seed
SAVED_KWARGS: dict[type, dict[str, Any]] = {
    CVaRReinforce: dict(threshold=-300.0, n_episodes_per_update=2, policy_kwargs=dict(net_arch=[8]))
}


@pytest.fixture(scope="module")
def saved_models(tmp_path_factory) -> dict[type, Any]:
    folder = tmp_path_factory.mktemp("bad_inputs")
    paths: dict[type, Any] = {}
    for algo in (ActionRobustDDPG, GamidTD3, AEAP, CVaRReinforce):
        paths[algo] = folder / f"{algo.__name__}.zip"
        algo("MlpPolicy", ENV_ID, seed=0, **SAVED_KWARGS.get(algo, TINY)).save(paths[algo])
    return paths


@pytest.fixture(scope="module")
def saved_model(saved_models: dict[type, Any]) -> Any:
    return saved_models[ActionRobustDDPG]


@pytest.mark.parametrize("algo, overrides, error, match", LOAD_CASES, ids=[_case_id(c) for c in LOAD_CASES])
def test_load_overrides(
    saved_models: dict[type, Any], algo: Any, overrides: dict[str, Any], error: type[Exception], match: str, monkeypatch
) -> None:
    monkeypatch.setattr(algo, "train", lambda *args, **kwargs: pytest.fail("training started"))
    monkeypatch.setattr(algo, "collect_rollouts", lambda *args, **kwargs: pytest.fail("training started"))
    with pytest.raises(error, match=match):
        algo.load(saved_models[algo], env=gym.make(ENV_ID), **overrides)


def test_good_numpy_values_pass() -> None:
    """The other side of the table: numpy scalars are numbers, a schedule is a learning rate."""
    model = ActionRobustDDPG(
        "MlpPolicy",
        ENV_ID,
        learning_rate=np.float32(1e-3),
        train_freq=(np.int64(2), "step"),
        seed=np.int64(3),
        gamma=np.float32(0.98),
        tau=np.float64(0.01),
        batch_size=np.int32(16),
        alpha=np.float16(0.25),
        n_actor_steps=np.uint8(4),
        action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)),
        **{key: value for key, value in TINY.items() if key != "batch_size"},
    )
    model.learn(80)
    assert model._n_updates > 0
    assert type(model.learning_rate) is float and type(model.seed) is int


def test_load_resolves_like_the_constructor(saved_model: Any) -> None:
    """``n_actor_steps=None`` means the mixture's default in load() as in __init__; an env id works as env."""
    model = ActionRobustDDPG.load(saved_model, env=ENV_ID, mixture="noisy", n_actor_steps=None, learning_rate=lambda p: 1e-4)
    assert (model.mixture, model.n_actor_steps) == ("noisy", 1)
    assert ActionRobustDDPG.load(saved_model, n_actor_steps=np.int64(4), seed=np.int64(9)).n_actor_steps == 4
    with pytest.raises(TypeError, match="env"):
        ActionRobustDDPG.load(saved_model, env=3.0)


class _NeverCalled:
    """A model that fails the test if the evaluator ever asks it for an action."""

    def predict(self, *args: Any, **kwargs: Any) -> Any:
        pytest.fail("an episode started")


def _evaluate(**kwargs: Any) -> Any:
    from sb3_robust.evaluation import evaluate_robustness

    arguments = dict(models={"never": _NeverCalled()}, env_id="InvertedPendulum-v5", params={"body_mass": [1.0]}, n_episodes=1)
    return evaluate_robustness(**{**arguments, **kwargs})


def _wrap(wrapper: str, **kwargs: Any) -> Any:
    from sb3_robust import wrappers

    return getattr(wrappers, wrapper)(gym.make("InvertedPendulum-v5"), **kwargs)


# (callable, exception, text the message must contain) for the tools around the algorithms
TOOL_CASES = [
    (lambda: _wrap("MassShiftWrapper", scale_range="12"), TypeError, "scale_range"),
    (lambda: _wrap("MassShiftWrapper", scale=True), TypeError, "scale"),
    (lambda: _wrap("MassShiftWrapper", scale=NAN), ValueError, "scale"),
    (lambda: _wrap("MassShiftWrapper", body_names=[]), ValueError, "body_names"),
    (lambda: _wrap("MassShiftWrapper", body_names=["no_such_body"]), ValueError, "body_names"),
    (
        lambda: _wrap("ParameterRandomizationWrapper", scales={"body_mass": 2.0}, indices={"body_mass": [1.7]}),
        TypeError,
        "indices",
    ),
    (lambda: _wrap("ParameterRandomizationWrapper", scale_ranges={"body_mass": (2.0, 1.0)}), ValueError, "scale_ranges"),
    (lambda: _wrap("ActionPerturbationWrapper", p=True), TypeError, "p"),
    (lambda: _wrap("ActionPerturbationWrapper", p=1.5), ValueError, "p"),
    (lambda: gym.make("DoubleIntegrator-v0", n_dof=True), TypeError, "n_dof"),
    (lambda: gym.make("DoubleIntegrator-v0", dt=NAN), ValueError, "dt"),
    (lambda: gym.make("DoubleIntegrator-v0", gamma=1.5), ValueError, "gamma"),
    (lambda: _evaluate(params={"body_mass": "12"}), TypeError, "params"),
    (lambda: _evaluate(params={"body_mass": [0.0]}), ValueError, "params"),
    (lambda: _evaluate(noise_probs=[1.5]), ValueError, "noise_probs"),
    (lambda: _evaluate(n_episodes=0), ValueError, "n_episodes"),
    (lambda: _evaluate(params={"body_mass[no_such_body]": [1.0]}), ValueError, "no_such_body"),
    (lambda: _evaluate(env_id="Pendulum-v1"), ValueError, "body_mass"),
    (lambda: _evaluate(obs_attacks=["pgd"]), ValueError, "eps"),
    (lambda: _evaluate(obs_attacks=["pgd"], eps=[0.1]), TypeError, "cannot attack model 'never'"),
]
TOOL_IDS = [
    "mass_shift-scale_range-str",
    "mass_shift-scale-bool",
    "mass_shift-scale-nan",
    "mass_shift-body_names-empty",
    "mass_shift-body_names-unknown",
    "parameters-indices-float",
    "parameters-range-reversed",
    "action_perturbation-p-bool",
    "action_perturbation-p-1.5",
    "double_integrator-n_dof-bool",
    "double_integrator-dt-nan",
    "double_integrator-gamma-1.5",
    "evaluator-params-str",
    "evaluator-params-zero",
    "evaluator-noise_probs-1.5",
    "evaluator-n_episodes-0",
    "evaluator-unknown-body",
    "evaluator-field-not-on-pendulum",
    "evaluator-attack-without-eps",
    "evaluator-gradient-attack-on-a-scripted-model",
]


@pytest.mark.parametrize("call, error, match", TOOL_CASES, ids=TOOL_IDS)
def test_tools(call: Any, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        call()


# ------------------------------------------------------------------------------------------------- model files
#
# Every sb3_robust algorithm records what it is when it saves; load() refuses another algorithm's file (or a plain
# SB3 one, or a damaged one) with one line naming the file and both algorithms, before SB3 reads the networks.


def _cvar_ac() -> Any:
    from sb3_robust import CVaRActorCritic

    return CVaRActorCritic


def _robust_dqn() -> Any:
    from sb3_robust import RobustDQN

    return RobustDQN


#: file name → (class, env id, kwargs) of a tiny saved model of every kind a user may hold
MODEL_FILES: dict[str, tuple[Any, str, dict[str, Any]]] = {
    "ar_ddpg": (ActionRobustDDPG, ENV_ID, TINY),
    "gamid_td3": (GamidTD3, ENV_ID, TINY),
    "aeap": (AEAP, ENV_ID, TINY),
    "cvar_reinforce": (CVaRReinforce, ENV_ID, SAVED_KWARGS[CVaRReinforce]),
    "cvar_actor_critic": (_cvar_ac, "CartPole-v1", dict(threshold=-30.0, policy_kwargs=dict(net_arch=[8]))),
    "robust_dqn": (_robust_dqn, "CartPole-v1", TINY),
    "td3": ("TD3", ENV_ID, TINY),
    "dqn": ("DQN", "CartPole-v1", TINY),
}


def _model_class(spec: Any) -> type[BaseAlgorithm]:
    import stable_baselines3

    if isinstance(spec, str):
        return getattr(stable_baselines3, spec)
    return spec if isinstance(spec, type) else spec()


@pytest.fixture(scope="module")
def model_files(tmp_path_factory) -> dict[str, Any]:
    folder = tmp_path_factory.mktemp("model_files")
    paths = {}
    for name, (spec, env_id, kwargs) in MODEL_FILES.items():
        paths[name] = folder / f"{name}.zip"
        _model_class(spec)("MlpPolicy", env_id, seed=0, **kwargs).save(paths[name])
    return paths


@pytest.mark.parametrize("loader", [name for name in MODEL_FILES if name not in ("dqn",)])
def test_load_refuses_another_algorithms_file(loader: str, model_files: dict[str, Any], monkeypatch) -> None:
    """Each class against every other kind of file: refused naming the file and both; its own file loads."""
    from sb3_robust.common.files import ModelFileError, algorithm_name, check_model_file

    cls = _model_class(MODEL_FILES[loader][0])
    for name, path in model_files.items():
        saved_cls = _model_class(MODEL_FILES[name][0])
        if name == loader or (algorithm_name(cls) is None and algorithm_name(saved_cls) is None):
            continue  # its own file; or SB3 class against SB3 file (SB3's own business)
        monkeypatch.setattr(saved_cls, "_setup_model", lambda *args, **kwargs: pytest.fail("the file was loaded"))
        with pytest.raises(ModelFileError) as error:
            if algorithm_name(cls) is None:
                check_model_file(path, cls)  # what the CLI runs before SB3's own load()
            else:
                cls.load(path)
        message = str(error.value)
        assert str(path) in message and "\n" not in message
        if algorithm_name(saved_cls) is not None:  # an sb3_robust file names what it is and what can load it
            assert f"model of {saved_cls.__name__}" in message or f"model of sb3_robust's {saved_cls.__name__}" in message
            assert f"{saved_cls.__name__}.load()" in message
        assert (algorithm_name(cls) or cls.__name__) in message
        monkeypatch.undo()
    check_model_file(model_files[loader], cls)
    assert getattr(cls.load(model_files[loader]), "sb3_robust_algorithm", None) == algorithm_name(cls)


def _damage(kind: str, good: Any, path: Any) -> None:
    import io
    import zipfile

    data = good.read_bytes()
    if kind == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "not a zip":
        path.write_text("policy weights, honest")
    elif kind == "bad json":
        with zipfile.ZipFile(io.BytesIO(data)) as source, zipfile.ZipFile(path, "w") as target:
            for item in source.namelist():
                target.writestr(item, b"{not json" if item == "data" else source.read(item))
    elif kind == "zip without data":
        with zipfile.ZipFile(path, "w") as target:
            target.writestr("notes.txt", "hello")


@pytest.mark.parametrize(
    "kind, match",
    [
        ("truncated", r"is truncated or not an SB3 model"),
        ("empty", r"is empty"),
        ("not a zip", r"not an SB3 model file: not a readable zip archive"),
        ("bad json", r"is damaged: its 'data' entry is not valid JSON"),
        ("zip without data", r"no 'data' entry"),
        ("missing", r"does not exist"),
    ],
)
def test_load_of_a_damaged_file_is_one_line(kind: str, match: str, model_files: dict[str, Any], tmp_path) -> None:
    from sb3_robust.common.files import ModelFileError

    path = tmp_path / "model.zip"
    _damage(kind, model_files["gamid_td3"], path)
    with pytest.raises(ModelFileError, match=match) as error:
        GamidTD3.load(path)
    assert str(path) in str(error.value) and "\n" not in str(error.value)
    if kind == "missing":
        assert isinstance(error.value, FileNotFoundError)  # as SB3 raises


def test_a_file_object_is_checked_and_left_where_it_was(model_files: dict[str, Any]) -> None:
    from sb3_robust.common.files import ModelFileError

    with open(model_files["aeap"], "rb") as file:
        with pytest.raises(ModelFileError, match="model of AEAP, not of GamidTD3"):
            GamidTD3.load(file)
        assert file.tell() == 0
        assert AEAP.load(file).sb3_robust_algorithm == "AEAP"


def test_a_file_without_the_record(model_files: dict[str, Any], tmp_path) -> None:
    """A file of sb3_robust 0.1 (no record) loads with a warning where its policy is the class's own, and a user
    may say what a file is through custom_objects; a user's subclass loads the files of the class it extends."""
    import io
    import json
    import warnings
    import zipfile

    from sb3_robust.common.files import ALGORITHM_KEY, ModelFileError

    def without_record(name: str) -> Any:
        path = tmp_path / f"old_{name}.zip"
        with zipfile.ZipFile(model_files[name]) as source, zipfile.ZipFile(path, "w") as target:
            for item in source.namelist():
                content = source.read(item)
                if item == "data":
                    data = json.loads(content)
                    del data[ALGORITHM_KEY]
                    content = json.dumps(data).encode()
                target.writestr(item, content)
        return path

    with pytest.warns(UserWarning, match="records no sb3_robust algorithm"):
        assert ActionRobustDDPG.load(without_record("ar_ddpg")).alpha == 0.1
    with pytest.raises(ModelFileError, match="not a model of ActionRobustDDPG"):
        ActionRobustDDPG.load(without_record("gamid_td3"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # said by the user: no warning
        assert isinstance(GamidTD3.load(without_record("gamid_td3"), custom_objects={ALGORITHM_KEY: "GamidTD3"}), GamidTD3)
    with pytest.raises(ModelFileError, match="model of AEAP"):
        GamidTD3.load(io.BytesIO(without_record("aeap").read_bytes()), custom_objects={ALGORITHM_KEY: "AEAP"})

    class MyGamid(GamidTD3):
        pass

    assert MyGamid.load(model_files["gamid_td3"]).sb3_robust_algorithm == "GamidTD3"
