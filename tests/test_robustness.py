"""Tests of the Tessler et al. (2019) robustness-evaluation protocol (sb3_robust.evaluation)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_robust.evaluation import (
    DEFAULT_MASS_SCALES,
    DEFAULT_NOISE_PROBS,
    EPISODE_COLUMNS,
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
    assert list(stats.columns) == ["model", "mass_scale", "noise_prob", "mean", "std", "min", "n"]
    assert list(stats["model"]) == ["a"] * 4 + ["b"] * 4
    a = stats[stats["model"] == "a"]
    assert list(a["mass_scale"]) == [0.5, 1.0, 1.0, 2.0]
    assert list(a["noise_prob"]) == [0.0, 0.0, 0.5, 0.0]
    np.testing.assert_allclose(a["mean"], [2.0, 4.0, -6.0, 1.0])
    np.testing.assert_allclose(a["std"], [1.0, 0.0, 0.0, 1.0])  # population std (ddof=0)
    np.testing.assert_allclose(a["min"], [1.0, 4.0, -6.0, 0.0])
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
    assert text.splitlines()[0].split() == ["model", "mass_scale", "noise_prob", "mean", "std", "min", "n"]
    assert "-6.00" in text
    assert "normalized_auc" in format_table(robustness_summary(_episode_df()), precision=3)


def _assert_png(path) -> None:
    assert path.exists() and path.stat().st_size > 0
    assert path.read_bytes()[:8] == PNG_MAGIC


def test_write_report(tmp_path, grid_df: pd.DataFrame) -> None:
    paths = write_report(grid_df, tmp_path / "out", prefix="td3")
    assert set(paths) == {"episodes", "summary", "robustness", "mass_sweep", "noise_heatmap"}
    for key in ("episodes", "summary", "robustness"):
        assert paths[key].suffix == ".csv" and paths[key].stat().st_size > 0
    pd.testing.assert_frame_equal(pd.read_csv(paths["episodes"]), grid_df, check_dtype=False)
    assert len(pd.read_csv(paths["summary"])) == 6
    _assert_png(paths["mass_sweep"])
    _assert_png(paths["noise_heatmap"])


def test_write_report_sweep_only(tmp_path) -> None:
    df = _episode_df()
    paths = write_report(df[df["noise_prob"] == 0.0], tmp_path)
    assert "noise_heatmap" not in paths
    assert paths["mass_sweep"] == tmp_path / "robustness_mass_sweep.png"
    _assert_png(paths["mass_sweep"])


def test_plots_of_hand_made_table(tmp_path) -> None:
    df = _episode_df()
    _assert_png(plot_mass_sweep(df, tmp_path / "sweep.png", title="hand-made"))
    _assert_png(plot_noise_heatmap(df, tmp_path / "all.png"))
    _assert_png(plot_noise_heatmap(df, tmp_path / "nested" / "b.png", model="b"))
    with pytest.raises(ValueError, match="model"):
        plot_noise_heatmap(df, tmp_path / "c.png", model="c")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(mass_scales=[]), "mass_scales"),
        (dict(mass_scales=[1.0, 0.0]), "mass_scales"),
        (dict(mass_scales=[-0.5]), "mass_scales"),
        (dict(mass_scales=[1.0, 1.0]), "mass_scales"),
        (dict(noise_probs=[]), "noise_probs"),
        (dict(noise_probs=[0.0, 1.5]), "noise_probs"),
        (dict(noise_probs=[-0.1]), "noise_probs"),
        (dict(n_episodes=0), "n_episodes"),
        (dict(n_episodes=2.5), "n_episodes"),
        (dict(noise_n_episodes=0), "noise_n_episodes"),
        (dict(seed=-1), "seed"),
    ],
)
def test_invalid_arguments(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match) as error:
        evaluate_robustness(ConstantPolicy(0.0), ENV_ID, **kwargs)
    assert "got" in str(error.value)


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


def test_non_mujoco_env_rejected() -> None:
    with pytest.raises(TypeError, match="MuJoCo"):
        evaluate_robustness(ConstantPolicy(0.0), "Pendulum-v1", mass_scales=[1.0], n_episodes=1)


def test_progress_bar(model: TD3) -> None:
    df = evaluate_robustness(model, ENV_ID, mass_scales=[1.0], n_episodes=2, progress_bar=True)
    assert len(df) == 2
