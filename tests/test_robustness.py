"""Tests of the Tessler et al. (2019) robustness-evaluation protocol (sb3_robust.evaluation)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from gymnasium.envs.mujoco.inverted_pendulum_v5 import InvertedPendulumEnv
from gymnasium.envs.registration import WrapperSpec
from matplotlib.figure import Figure
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import sb3_robust.evaluation.grid
import sb3_robust.evaluation.plots
from sb3_robust.evaluation import (
    CELL_COLUMNS,
    DEFAULT_MASS_SCALES,
    DEFAULT_NOISE_PROBS,
    EPISODE_COLUMNS,
    check_mass_env,
    evaluate_robustness,
    format_table,
    plot_mass_sweep,
    plot_noise_heatmap,
    robustness_summary,
    summarize,
    write_report,
)

ENV_ID = "InvertedPendulum-v5"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class ConstantPolicy:
    """Plays the same action whatever the observation; records the observations it is shown."""

    def __init__(self, action: float) -> None:
        self.action = np.array([action], dtype=np.float32)
        self.observations: list[np.ndarray] = []

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        self.observations.append(np.array(observation, copy=True))
        return self.action.copy(), None


class ExplodingPolicy:
    """Fails the test if it is ever asked for an action (argument and env checks must come first)."""

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        raise AssertionError("predict was called: the checks should have failed before any episode ran")


class NaNRewardPendulum(InvertedPendulumEnv):
    """InvertedPendulum whose rewards are NaN."""

    def step(self, action):
        obs, _, terminated, truncated, info = super().step(action)
        return obs, float("nan"), terminated, truncated, info


class SelfRandomisingPendulum(InvertedPendulumEnv):
    """InvertedPendulum that draws its own masses on every reset (not through our wrappers)."""

    def reset_model(self):
        nominal = getattr(self, "_nominal_mass", None)
        if nominal is None:
            nominal = self._nominal_mass = self.model.body_mass.copy()
        self.model.body_mass[:] = nominal * self.np_random.uniform(0.5, 1.5)
        return super().reset_model()


TEST_ENVS = {
    # an env id that already shifts the masses, or randomises them: a mass sweep on it would measure nothing
    "sb3_robust_test/ShiftedPendulum-v0": dict(
        entry_point=InvertedPendulumEnv,
        max_episode_steps=1000,
        additional_wrappers=(WrapperSpec("MassShiftWrapper", "sb3_robust.wrappers:MassShiftWrapper", {"scale": 1.5}),),
    ),
    "sb3_robust_test/RandomMassPendulum-v0": dict(
        entry_point=InvertedPendulumEnv,
        max_episode_steps=1000,
        additional_wrappers=(
            WrapperSpec("MassShiftWrapper", "sb3_robust.wrappers:MassShiftWrapper", {"scale_range": (0.5, 1.5)}),
        ),
    ),
    "sb3_robust_test/NaNRewardPendulum-v0": dict(entry_point=NaNRewardPendulum, max_episode_steps=1000),
    "sb3_robust_test/SelfRandomisingPendulum-v0": dict(entry_point=SelfRandomisingPendulum, max_episode_steps=1000),
}


@pytest.fixture(scope="module", autouse=True)
def test_envs():
    for env_id, spec in TEST_ENVS.items():
        gym.register(env_id, **spec)
    yield
    for env_id in TEST_ENVS:
        gym.registry.pop(env_id, None)


@pytest.fixture(scope="module")
def model() -> TD3:
    return TD3("MlpPolicy", ENV_ID, policy_kwargs=dict(net_arch=[16]), seed=0)


@pytest.fixture(scope="module")
def grid_df(model: TD3) -> pd.DataFrame:
    return evaluate_robustness(
        {"td3": model}, ENV_ID, mass_scales=[0.5, 1.0, 2.0], noise_probs=[0.0, 0.5], n_episodes=3, noise_n_episodes=2
    )


def _episode_df() -> pd.DataFrame:
    """A hand-made episode table with known statistics."""
    rows = [
        # model, mass_scale, noise_prob, episode, return, length
        ("a", 0.5, 0.0, 0, 1.0, 10),
        ("a", 0.5, 0.0, 1, 3.0, 10),
        ("a", 1.0, 0.0, 0, 4.0, 10),
        ("a", 1.0, 0.0, 1, 4.0, 10),
        ("a", 2.0, 0.0, 0, 0.0, 10),
        ("a", 2.0, 0.0, 1, 2.0, 10),
        ("a", 1.0, 0.5, 0, -6.0, 10),
        ("b", 0.5, 0.0, 0, 10.0, 10),
        ("b", 1.0, 0.0, 0, 10.0, 10),
        ("b", 2.0, 0.0, 0, 7.0, 10),
        ("b", 1.0, 0.5, 0, 5.0, 10),
    ]
    return pd.DataFrame(rows, columns=list(EPISODE_COLUMNS))


def test_default_grids() -> None:
    assert len(DEFAULT_MASS_SCALES) == 21
    assert DEFAULT_MASS_SCALES[:3] == (0.5, 0.55, 0.6)
    assert DEFAULT_MASS_SCALES[10:13] == (1.0, 1.1, 1.2)
    assert DEFAULT_MASS_SCALES[-1] == 2.0
    assert np.all(np.diff(DEFAULT_MASS_SCALES) > 0)
    assert DEFAULT_NOISE_PROBS[0] == 0.0
    assert all(0.0 <= p <= 1.0 for p in DEFAULT_NOISE_PROBS)


def test_table_shape_and_columns(grid_df: pd.DataFrame) -> None:
    assert tuple(grid_df.columns) == EPISODE_COLUMNS
    # noise-free cells: n_episodes=3 per mass; noisy cells: noise_n_episodes=2
    assert len(grid_df) == 3 * 3 + 3 * 2
    counts = grid_df.groupby(["mass_scale", "noise_prob"]).size()
    assert (counts.xs(0.0, level="noise_prob") == 3).all()
    assert (counts.xs(0.5, level="noise_prob") == 2).all()
    assert set(grid_df["model"]) == {"td3"}
    assert grid_df["episode"].dtype.kind == "i"
    assert grid_df["length"].dtype.kind == "i"
    assert grid_df["return"].dtype.kind == "f"
    assert (grid_df["length"] >= 1).all()
    # InvertedPendulum-v5 pays +1 per step but 0 on the step where the (untrained) agent drops the pole
    np.testing.assert_allclose(grid_df["return"], grid_df["length"] - 1)


def test_deterministic(model: TD3, grid_df: pd.DataFrame) -> None:
    again = evaluate_robustness(
        {"td3": model}, ENV_ID, mass_scales=[0.5, 1.0, 2.0], noise_probs=[0.0, 0.5], n_episodes=3, noise_n_episodes=2
    )
    pd.testing.assert_frame_equal(grid_df, again)


def test_simple_call_names_model_by_class(model: TD3) -> None:
    df = evaluate_robustness(model, ENV_ID, mass_scales=[0.5, 1, 2], n_episodes=1)
    assert list(df["model"].unique()) == ["TD3"]
    assert df["noise_prob"].eq(0.0).all()
    assert list(df["mass_scale"]) == [0.5, 1.0, 2.0]


def test_models_face_same_initial_states(model: TD3) -> None:
    df = evaluate_robustness({"a": model, "b": model}, ENV_ID, mass_scales=[1.0, 2.0], noise_probs=[0.0, 0.5], n_episodes=2)
    a = df[df["model"] == "a"].drop(columns="model").reset_index(drop=True)
    b = df[df["model"] == "b"].drop(columns="model").reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)


def test_mass_changes_dynamics() -> None:
    # a constant push: the cart's acceleration (and hence when the pole falls) depends on the masses
    df = evaluate_robustness(ConstantPolicy(0.3), ENV_ID, mass_scales=[0.5, 1.0, 2.0], n_episodes=2)
    lengths = df.groupby("mass_scale")["length"].mean()
    assert lengths.nunique() > 1, lengths


def test_action_noise_changes_returns() -> None:
    df = evaluate_robustness(ConstantPolicy(0.3), ENV_ID, mass_scales=[1.0], noise_probs=[0.0, 1.0], n_episodes=3)
    clean = df[df["noise_prob"] == 0.0]["length"].to_numpy()
    noisy = df[df["noise_prob"] == 1.0]["length"].to_numpy()
    assert not np.array_equal(clean, noisy)


def test_vec_normalize_applied_to_observations() -> None:
    venv = VecNormalize(make_vec_env(ENV_ID, n_envs=1), norm_obs=True, norm_reward=False, clip_obs=100.0)
    venv.obs_rms.mean = np.array([0.1, -0.2, 0.3, -0.4])
    venv.obs_rms.var = np.array([4.0, 0.25, 1.0, 9.0])
    raw_policy, normalised_policy = ConstantPolicy(0.1), ConstantPolicy(0.1)
    raw = evaluate_robustness({"p": raw_policy}, ENV_ID, mass_scales=[1.0], n_episodes=1)
    normalised = evaluate_robustness(
        {"p": normalised_policy}, ENV_ID, mass_scales=[1.0], n_episodes=1, vec_normalize={"p": venv}
    )
    pd.testing.assert_frame_equal(raw, normalised)  # returns are the raw env rewards
    expected = (np.stack(raw_policy.observations) - venv.obs_rms.mean) / np.sqrt(venv.obs_rms.var + venv.epsilon)
    np.testing.assert_allclose(np.stack(normalised_policy.observations), expected, rtol=1e-5, atol=1e-6)
    venv.close()


def test_summarize_math() -> None:
    stats = summarize(_episode_df())
    assert list(stats.columns) == list(CELL_COLUMNS)
    assert CELL_COLUMNS == ("model", "mass_scale", "noise_prob", "mean", "std", "min", "q25", "q75", "max", "n")
    assert list(stats["model"]) == ["a"] * 4 + ["b"] * 4
    a = stats[stats["model"] == "a"]
    assert list(a["mass_scale"]) == [0.5, 1.0, 1.0, 2.0]
    assert list(a["noise_prob"]) == [0.0, 0.0, 0.5, 0.0]
    np.testing.assert_allclose(a["mean"], [2.0, 4.0, -6.0, 1.0])
    np.testing.assert_allclose(a["std"], [1.0, 0.0, 0.0, 1.0])  # population std (ddof=0)
    np.testing.assert_allclose(a["min"], [1.0, 4.0, -6.0, 0.0])
    np.testing.assert_allclose(a["q25"], [1.5, 4.0, -6.0, 0.5])  # linear interpolation between order statistics
    np.testing.assert_allclose(a["q75"], [2.5, 4.0, -6.0, 1.5])
    np.testing.assert_allclose(a["max"], [3.0, 4.0, -6.0, 2.0])
    assert list(a["n"]) == [2, 2, 1, 2]


def test_robustness_summary_math() -> None:
    summary = robustness_summary(_episode_df())
    assert list(summary["model"]) == ["a", "b"]
    a, b = summary.iloc[0], summary.iloc[1]
    # a: mean curve R(0.5)=2, R(1)=4, R(2)=1
    assert a["nominal_return"] == 4.0
    assert a["worst_case_return"] == 1.0
    assert a["worst_case_mass_scale"] == 2.0
    # trapezoid: (2+4)/2*0.5 + (4+1)/2*1.0 = 4.0 over a range of 1.5
    assert a["normalized_auc"] == pytest.approx(4.0 / 1.5)
    assert (a["mass_min"], a["mass_max"], a["n_masses"]) == (0.5, 2.0, 3)
    # b: R = 10, 10, 7 -> (10*0.5 + 8.5*1.0) / 1.5 = 9
    assert b["nominal_return"] == 10.0
    assert b["worst_case_return"] == 7.0
    assert b["normalized_auc"] == pytest.approx(9.0)
    # the noisy slice: a single mass gives AUC = its mean, no nominal gap
    noisy = robustness_summary(_episode_df(), noise_prob=0.5)
    np.testing.assert_allclose(noisy["normalized_auc"], [-6.0, 5.0])
    np.testing.assert_allclose(noisy["nominal_return"], [-6.0, 5.0])


def test_robustness_summary_without_nominal_mass() -> None:
    df = _episode_df()
    summary = robustness_summary(df[df["mass_scale"] != 1.0])
    assert summary["nominal_return"].isna().all()


def test_format_table() -> None:
    text = format_table(summarize(_episode_df()))
    assert text.splitlines()[0].split() == list(CELL_COLUMNS)
    assert "-6.00" in text
    assert "normalized_auc" in format_table(robustness_summary(_episode_df()), precision=3)


def _assert_png(path) -> None:
    assert path.exists() and path.stat().st_size > 0
    assert path.read_bytes()[:8] == PNG_MAGIC


def test_write_report(tmp_path, grid_df: pd.DataFrame) -> None:
    paths = write_report(grid_df, tmp_path / "out", prefix="td3", env_id=ENV_ID)
    assert set(paths) == {"episodes", "per_cell", "per_model", "mass_sweep", "noise_heatmap"}
    expected_names = {
        "episodes": "td3_episodes.csv",
        "per_cell": "td3_per_cell.csv",
        "per_model": "td3_per_model.csv",
        "mass_sweep": "td3_mass_sweep.png",
        "noise_heatmap": "td3_noise_heatmap.png",
    }
    assert {key: path.name for key, path in paths.items()} == expected_names
    assert all(path.parent == tmp_path / "out" for path in paths.values())
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(expected_names.values())
    pd.testing.assert_frame_equal(pd.read_csv(paths["episodes"]), grid_df, check_dtype=False)
    per_cell = pd.read_csv(paths["per_cell"])  # 3 masses x 2 noise levels, one model
    assert tuple(per_cell.columns) == CELL_COLUMNS and len(per_cell) == 6
    per_model = pd.read_csv(paths["per_model"])  # one row per model
    assert list(per_model["model"]) == ["td3"]
    assert {"nominal_return", "worst_case_return", "normalized_auc"} <= set(per_model.columns)
    _assert_png(paths["mass_sweep"])
    _assert_png(paths["noise_heatmap"])


def test_write_report_sweep_only(tmp_path) -> None:
    df = _episode_df()
    paths = write_report(df[df["noise_prob"] == 0.0], tmp_path)
    assert set(paths) == {"episodes", "per_cell", "per_model", "mass_sweep"}
    assert paths["mass_sweep"] == tmp_path / "robustness_mass_sweep.png"
    assert paths["per_model"] == tmp_path / "robustness_per_model.csv"
    _assert_png(paths["mass_sweep"])


def test_write_report_noisy_only(tmp_path) -> None:
    df = _episode_df()
    paths = write_report(df[df["noise_prob"] > 0.0], tmp_path)
    assert set(paths) == {"episodes", "per_cell"}  # no noise-free sweep, a single noise level


def test_write_report_unwritable_folder(tmp_path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    with pytest.raises(ValueError, match="out_dir") as error:
        write_report(_episode_df(), afile / "out")
    assert "got" in str(error.value)
    with pytest.raises(ValueError, match=r"out_dir.*which is a file"):
        write_report(_episode_df(), afile)
    assert [p.name for p in tmp_path.iterdir()] == ["afile"]  # nothing written
    assert afile.read_text() == "not a folder"
    with pytest.raises(TypeError, match="out_dir"):
        write_report(_episode_df(), 3)


@pytest.fixture
def figures(monkeypatch) -> list[Figure]:
    """The figures the plot functions draw."""
    drawn: list[Figure] = []

    class RecordingFigure(Figure):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            drawn.append(self)

    monkeypatch.setattr(sb3_robust.evaluation.plots, "Figure", RecordingFigure)
    return drawn


def test_mass_sweep_band_is_interquartile_range(tmp_path, figures) -> None:
    # a skewed cell: mean + std = 750 + 433 would run above the best return, 1000
    rows = [("a", 1.0, 0.0, i, r, 10) for i, r in enumerate([0.0, 1000.0, 1000.0, 1000.0])]
    rows += [("a", 2.0, 0.0, i, r, 10) for i, r in enumerate([10.0, 20.0, 30.0, 40.0])]
    df = pd.DataFrame(rows, columns=list(EPISODE_COLUMNS))
    stats = summarize(df)
    np.testing.assert_allclose(stats["q25"], [750.0, 17.5])
    np.testing.assert_allclose(stats["q75"], [1000.0, 32.5])
    assert (stats["mean"] + stats["std"] > stats["max"]).any()  # what the old band did
    plot_mass_sweep(df, tmp_path / "sweep.png", env_id=ENV_ID)
    (ax,) = figures[0].axes
    (band,) = ax.collections
    y = band.get_paths()[0].vertices[:, 1]
    assert y.min() >= df["return"].min() and y.max() <= df["return"].max()
    np.testing.assert_allclose([y.min(), y.max()], [17.5, 1000.0])
    assert ax.get_title() == f"{ENV_ID}: return vs relative mass (action noise p = 0)"
    assert "25th–75th percentile" in ax.get_ylabel()
    assert "25th–75th percentile of episodes" in [text.get_text() for text in ax.get_legend().get_texts()]


def test_band_within_returns_of_real_grid(grid_df: pd.DataFrame) -> None:
    stats = summarize(grid_df)
    assert (stats["min"] <= stats["q25"]).all() and (stats["q25"] <= stats["q75"]).all()
    assert (stats["q75"] <= stats["max"]).all()


def test_heatmap_names_env(tmp_path, figures) -> None:
    plot_noise_heatmap(_episode_df(), tmp_path / "heat.png", env_id=ENV_ID)
    assert figures[0].get_suptitle().startswith(f"{ENV_ID}: mean return")
    plot_mass_sweep(_episode_df(), tmp_path / "sweep.png")
    assert figures[1].axes[0].get_title() == "Return vs relative mass (action noise p = 0)"


def test_plots_of_hand_made_table(tmp_path) -> None:
    df = _episode_df()
    _assert_png(plot_mass_sweep(df, tmp_path / "sweep.png", title="hand-made"))
    _assert_png(plot_noise_heatmap(df, tmp_path / "all.png"))
    _assert_png(plot_noise_heatmap(df, tmp_path / "nested" / "b.png", model="b"))
    with pytest.raises(ValueError, match="model"):
        plot_noise_heatmap(df, tmp_path / "c.png", model="c")
    (tmp_path / "afile").write_text("")
    with pytest.raises(ValueError, match="path"):
        plot_mass_sweep(df, tmp_path / "afile" / "sweep.png")


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(mass_scales=[]), ValueError, "mass_scales"),
        (dict(mass_scales=[1.0, 0.0]), ValueError, "mass_scales"),
        (dict(mass_scales=[-0.5]), ValueError, "mass_scales"),
        (dict(mass_scales=[1.0, 1.0]), ValueError, "mass_scales"),
        (dict(mass_scales=[1.0, float("nan")]), ValueError, "mass_scales"),
        (dict(mass_scales="12"), TypeError, "mass_scales"),  # not [1, 2]
        (dict(mass_scales=True), TypeError, "mass_scales"),
        (dict(mass_scales=[True, 2.0]), TypeError, "mass_scales"),
        (dict(mass_scales=["1.0"]), TypeError, "mass_scales"),
        (dict(noise_probs=[]), ValueError, "noise_probs"),
        (dict(noise_probs=[0.0, 1.5]), ValueError, "noise_probs"),
        (dict(noise_probs=[-0.1]), ValueError, "noise_probs"),
        (dict(noise_probs=[0.0, 0.0]), ValueError, "noise_probs"),
        (dict(noise_probs="01"), TypeError, "noise_probs"),
        (dict(noise_probs=[False, True]), TypeError, "noise_probs"),
        (dict(n_episodes=0), ValueError, "n_episodes"),
        (dict(n_episodes=2.5), TypeError, "n_episodes"),
        (dict(n_episodes=True), TypeError, "n_episodes"),
        (dict(noise_n_episodes=0), ValueError, "noise_n_episodes"),
        (dict(seed=-1), ValueError, "seed"),
        (dict(seed=None), TypeError, "seed"),
        (dict(body_names=[]), ValueError, "body_names"),
        (dict(body_names=["cart", 3]), TypeError, "body_names"),
        (dict(body_names=["no_such_body"]), ValueError, "body_names"),
        (dict(env_kwargs=[("max_episode_steps", 5)]), TypeError, "env_kwargs"),
        (dict(deterministic="yes"), TypeError, "deterministic"),
        (dict(progress_bar=1), TypeError, "progress_bar"),
    ],
)
def test_invalid_arguments(kwargs, error, match) -> None:
    # the checks run before any episode: ExplodingPolicy is never asked for an action
    with pytest.raises(error, match=match) as raised:
        evaluate_robustness(ExplodingPolicy(), ENV_ID, **kwargs)
    assert "got" in str(raised.value)


def test_numpy_grids_accepted() -> None:
    df = evaluate_robustness(
        ConstantPolicy(0.0),
        ENV_ID,
        mass_scales=np.array([0.5, 1.0], dtype=np.float32),
        noise_probs=np.float64(0.0),
        n_episodes=np.int64(1),
        seed=np.int32(3),
        body_names="pole",
    )
    assert list(df["mass_scale"]) == [0.5, 1.0]
    assert df["mass_scale"].dtype == np.float64
    assert df["noise_prob"].eq(0.0).all()


def test_invalid_models(model: TD3) -> None:
    with pytest.raises(ValueError, match="model names must be unique"):
        evaluate_robustness([model, model], ENV_ID, mass_scales=[1.0], n_episodes=1)
    with pytest.raises(ValueError, match="models"):
        evaluate_robustness({}, ENV_ID, mass_scales=[1.0], n_episodes=1)
    with pytest.raises(TypeError, match="predict"):
        evaluate_robustness({"x": object()}, ENV_ID, mass_scales=[1.0], n_episodes=1)
    with pytest.raises(ValueError, match="vec_normalize"):
        evaluate_robustness({"a": model}, ENV_ID, mass_scales=[1.0], n_episodes=1, vec_normalize={"b": None})


def test_invalid_tables(tmp_path) -> None:
    with pytest.raises(ValueError, match="missing the columns"):
        summarize(pd.DataFrame({"model": ["a"]}))
    with pytest.raises(ValueError, match="empty"):
        summarize(pd.DataFrame(columns=list(EPISODE_COLUMNS)))
    df = _episode_df()
    with pytest.raises(ValueError, match="noise_prob"):
        robustness_summary(df[df["noise_prob"] > 0])
    with pytest.raises(ValueError, match="prefix"):
        write_report(df, tmp_path, prefix="a/b")


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "CartPole-v1"])
def test_non_mujoco_env_rejected(env_id: str) -> None:
    with pytest.raises(TypeError, match=f"env_id '{env_id}' is not a MuJoCo environment"):
        evaluate_robustness({"x": ExplodingPolicy()}, env_id, mass_scales=[0.5, 1.0], n_episodes=1)
    with pytest.raises(TypeError, match=r"env_id.*MuJoCo"):
        check_mass_env(env_id)


def test_check_mass_env() -> None:
    assert check_mass_env(ENV_ID) is None
    assert check_mass_env(ENV_ID, env_kwargs={"max_episode_steps": 5}, body_names=["pole"]) is None
    with pytest.raises(ValueError, match=r"body_names.*'nope'.*InvertedPendulum-v5"):
        check_mass_env(ENV_ID, body_names=["nope"])
    with pytest.raises(ValueError, match="body_names"):
        check_mass_env(ENV_ID, body_names=[])
    with pytest.raises(TypeError, match="env_id"):
        check_mass_env(3)


@pytest.mark.parametrize("env_id", ["sb3_robust_test/ShiftedPendulum-v0", "sb3_robust_test/RandomMassPendulum-v0"])
def test_env_that_already_shifts_mass_rejected(env_id: str) -> None:
    with pytest.raises(ValueError, match="does not run at the requested mass factor"):
        check_mass_env(env_id)
    with pytest.raises(ValueError, match="mass sweep on it would measure nothing"):
        evaluate_robustness({"x": ExplodingPolicy()}, env_id, mass_scales=[1.0], n_episodes=1)


def test_env_that_randomises_its_own_masses_rejected() -> None:
    """An env that changes model.body_mass in its own reset (no sb3_robust wrapper reports it) is caught too."""
    with pytest.raises(ValueError, match=r"changes model\.body_mass on reset"):
        check_mass_env("sb3_robust_test/SelfRandomisingPendulum-v0")
    with pytest.raises(ValueError, match="measure nothing"):
        evaluate_robustness({"x": ExplodingPolicy()}, "sb3_robust_test/SelfRandomisingPendulum-v0", mass_scales=[1.0])


def test_mass_checked_after_every_reset(monkeypatch) -> None:
    # without the up-front check, the first reset of a cell finds the env at 1.5 x the asked mass
    monkeypatch.setattr(sb3_robust.evaluation.grid, "check_mass_env", lambda *args, **kwargs: None)
    with pytest.raises(ValueError, match=r"mass_scale=2, .*the simulation uses 3\.0"):
        evaluate_robustness({"x": ExplodingPolicy()}, "sb3_robust_test/ShiftedPendulum-v0", mass_scales=[2.0], n_episodes=1)


class ConstantActionPolicy(ConstantPolicy):
    """Returns a fixed array, NaN and inf included."""

    def __init__(self, action) -> None:
        super().__init__(0.0)
        self.action = np.asarray(action, dtype=np.float32)


@pytest.mark.parametrize("action", [[np.nan], [np.inf], [-np.inf]])
def test_non_finite_action_rejected(action) -> None:
    with pytest.raises(ValueError, match=r"model \'broken\' returned a non-finite action .* at mass_scale=0\.5, .*episode 0"):
        evaluate_robustness({"broken": ConstantActionPolicy(action)}, ENV_ID, mass_scales=[0.5], n_episodes=1)


def test_non_finite_action_names_the_broken_model() -> None:
    models = {"good": ConstantPolicy(0.0), "ar_ddpg": ConstantActionPolicy([np.nan])}
    with pytest.raises(ValueError, match="model 'ar_ddpg' returned a non-finite action"):
        evaluate_robustness(models, ENV_ID, mass_scales=[1.0], n_episodes=1)


@pytest.mark.filterwarnings("ignore:.*reward is a NaN")
def test_non_finite_reward_rejected() -> None:
    with pytest.raises(ValueError, match="non-finite reward"):
        evaluate_robustness(ConstantPolicy(0.0), "sb3_robust_test/NaNRewardPendulum-v0", mass_scales=[1.0], n_episodes=1)


def test_progress_bar(model: TD3) -> None:
    df = evaluate_robustness(model, ENV_ID, mass_scales=[1.0], n_episodes=2, progress_bar=True)
    assert len(df) == 2
