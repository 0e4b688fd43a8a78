"""Tests of the robustness statistics and figures (sb3_robust.evaluation.statistics and .plots), on hand-made tables."""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
import pytest

from sb3_robust.common.risk import empirical_cvar
from sb3_robust.evaluation.plots import plot_attack_curves, plot_heatmap, plot_noise_heatmap, plot_parameter_curves
from sb3_robust.evaluation.statistics import (
    ATTACK_COLUMNS,
    CELL_STAT_COLUMNS,
    COMPARE_COLUMNS,
    CONTENDER_COLUMNS,
    attack_summary,
    bootstrap_ci,
    compare,
    contender_summary,
    cvar,
    format_table,
    iqm,
    member_summary,
    parameter_columns,
    summarize,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
NO_INTERVAL = "n=1: no interval"  # sb3_robust.evaluation.statistics.NO_INTERVAL
#: The linear test surface: its trapezoid integral is exact, its box mean is R at the box's centre.
LINEAR_AXES = {"a": (0.5, 1.0, 2.0), "b": (0.8, 1.0, 1.2)}

ReturnFn = Callable[[str, int, dict, float, str, float], float]


def linear(model: str, member: int, point: dict, noise_prob: float, attack: str, eps: float) -> float:
    return 100.0 + 10.0 * point.get("a", 1.0) + 20.0 * point.get("b", 1.0) - 100.0 * noise_prob - 200.0 * eps


def make_table(
    returns: ReturnFn = linear,
    models: Sequence[str] = ("m",),
    n_members: int = 1,
    axes: Mapping[str, Sequence[float]] | None = None,
    noise_probs: Sequence[float] = (0.0,),
    noise_modes: Sequence[str] = ("pr",),
    attacks: Mapping[str, Sequence[float]] | None = None,
    search: Sequence[dict] = (),
    n_episodes: int = 2,
    spread: float = 1.0,
) -> pd.DataFrame:
    """
    A per-episode table with the column layout of .design8.md. Episode ``i`` of a cell returns
    ``returns(...) + spread * (-1, +1, -1, ...)[i]``: with an even ``n_episodes`` the cell mean is ``returns(...)``.
    ``search`` holds points (axis -> factor) re-evaluated as ``source == "search"``, each preceded by a
    ``search_trial`` episode with an absurd return that every statistic must ignore.
    """
    axes = dict(LINEAR_AXES if axes is None else axes)
    names = list(axes)
    rows = []

    def add(model, member, point, mode, p, attack, eps, source, trial=-1, value=None):
        for episode in range(n_episodes):
            base = returns(model, member, point, p, attack, eps) if value is None else value
            sign = -1.0 if episode % 2 == 0 else 1.0
            record = {"model": model, "member": member} | {axis: float(point[axis]) for axis in names}
            record |= {"noise_mode": mode, "noise_prob": float(p), "attack": attack, "eps": float(eps), "source": source}
            record |= {"trial": trial, "episode": episode, "seed": 1000 + episode}
            rows.append(record | {"return": base + spread * sign, "episode_length": 10})

    nominal = dict.fromkeys(names, 1.0)
    for model, member in itertools.product(models, range(n_members)):
        for values in itertools.product(*axes.values()):
            point = dict(zip(names, values, strict=True))
            for mode, p in itertools.product(noise_modes, noise_probs):
                add(model, member, point, mode, p, "none", 0.0, "grid")
        for kind, budgets in (attacks or {}).items():
            for eps in budgets:
                add(model, member, nominal, noise_modes[0], 0.0, kind, eps, "attack")
        for trial, point in enumerate(search):
            add(model, member, point, noise_modes[0], 0.0, "none", 0.0, "search_trial", trial=trial, value=-1e6)
            add(model, member, point, noise_modes[0], 0.0, "none", 0.0, "search")
    columns = ["model", "member", *names, "noise_mode", "noise_prob", "attack", "eps", "source", "trial", "episode"]
    return pd.DataFrame(rows, columns=[*columns, "seed", "return", "episode_length"])


# ---------------------------------------------------------------------------------------------
# parameter_columns, iqm, cvar, bootstrap_ci
# ---------------------------------------------------------------------------------------------


def test_parameter_columns() -> None:
    assert parameter_columns(make_table()) == ["a", "b"]
    assert parameter_columns(make_table(axes={})) == []
    with_extra = make_table(axes={"body_mass[torso,thigh]": (0.5, 1.0)}).assign(train_seed=7)
    assert parameter_columns(with_extra) == ["body_mass[torso,thigh]"]  # columns appended at the end are not axes


def test_iqm_hand_computed() -> None:
    assert iqm([1, 2, 3, 4, 5, 6, 7, 8]) == pytest.approx(4.5)  # 2 cut at each end: mean(3, 4, 5, 6)
    assert iqm([10.0, 1.0, 2.0, 3.0]) == pytest.approx(2.5)  # 1 cut at each end: mean(2, 3)
    assert iqm([1.0, 2.0, 100.0]) == pytest.approx(103 / 3)  # int(0.75) = 0: nothing cut
    assert iqm(np.array([[7.0]])) == 7.0


def test_cvar_hand_computed_and_cost_side_relation() -> None:
    returns = np.array([5.0, 1.0, 4.0, 2.0, 3.0])
    assert cvar(returns, 0.4) == pytest.approx(1.5)  # the 2 worst: 1, 2
    assert cvar(returns, 0.3) == pytest.approx(1.5)  # ceil(1.5) = 2
    assert cvar(returns, 0.1) == pytest.approx(1.0)  # at least one value
    assert cvar(returns, 1.0) == pytest.approx(3.0)  # the mean
    sample = np.random.default_rng(0).normal(size=10)
    assert cvar(sample, 0.2) == pytest.approx(-empirical_cvar(-sample, 0.8))  # alpha * N integer: equal
    sample = sample[:7]
    assert cvar(sample, 0.2) >= -empirical_cvar(-sample, 0.8) - 1e-12  # the atom taken whole


@pytest.mark.parametrize(("statistic", "truth"), [("mean", 3.0), ("median", 3.0)])
def test_bootstrap_ci_coverage(statistic: str, truth: float) -> None:
    rng = np.random.default_rng(12345)
    covered = 0
    for repetition in range(200):
        low, high = bootstrap_ci(rng.normal(3.0, 1.0, size=30), statistic, 0.95, n_resamples=1000, seed=repetition)
        covered += low <= truth <= high
    assert 0.88 <= covered / 200 <= 0.99


def test_bootstrap_ci_edge_cases() -> None:
    assert bootstrap_ci([4.2]) == (4.2, 4.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert bootstrap_ci([2.0] * 10, "mean") == (2.0, 2.0)
    sample = np.random.default_rng(1).normal(size=20)
    low, high = bootstrap_ci(sample, "iqm", seed=3)
    assert low < iqm(sample) < high
    assert bootstrap_ci(sample, "iqm", seed=3) == (low, high)  # seeded: reproducible
    narrow = bootstrap_ci(sample, "mean", confidence=0.5)
    wide = bootstrap_ci(sample, "mean", confidence=0.99)
    assert wide[0] < narrow[0] < narrow[1] < wide[1]
    # a callable without ``axis`` is evaluated resample by resample
    custom = bootstrap_ci(sample, lambda x: float(np.max(x) - np.min(x)), n_resamples=200)
    assert 0.0 < custom[0] <= custom[1]


# ---------------------------------------------------------------------------------------------
# summarize
# ---------------------------------------------------------------------------------------------


def test_summarize_cells_and_ci_unit_switch() -> None:
    # one member: the unit is the episode; pooled episodes -3, -1, 1, 3 around 0 (spread 1 and 3)
    def per_episode(model, member, point, p, attack, eps):
        return 0.0

    one = make_table(per_episode, axes={"a": (1.0,)}, n_episodes=4, spread=2.0)
    one.loc[one["episode"] >= 2, "return"] *= 3.0  # episodes -2, 2, -6, 6
    cell = summarize(one, n_resamples=500)
    assert list(cell.columns) == ["model", "a", "noise_mode", "noise_prob", "attack", "eps", "source", *CELL_STAT_COLUMNS]
    assert cell["n_members"].tolist() == [1] and cell["n"].tolist() == [4]
    assert cell["iqm"].iloc[0] == pytest.approx(0.0)  # mean(-2, 2)
    assert cell["std"].iloc[0] == pytest.approx(np.std([-2, 2, -6, 6]))  # ddof = 0
    assert cell["iqm_ci_low"].iloc[0] < 0.0 < cell["iqm_ci_high"].iloc[0]  # resampled episodes: a spread

    # three members with means 0, 10, 50: the unit is the member mean
    def by_member(model, member, point, p, attack, eps):
        return (0.0, 10.0, 50.0)[member]

    three = make_table(by_member, n_members=3, axes={"a": (1.0,)}, n_episodes=2)
    cell = summarize(three, n_resamples=500).iloc[0]
    assert cell["n_members"] == 3 and cell["n"] == 6
    assert cell["iqm"] == pytest.approx(20.0)  # iqm(0, 10, 50); the pooled episodes would give 17.5
    assert iqm(three["return"]) == pytest.approx(17.5)
    assert 0.0 <= cell["iqm_ci_low"] < cell["iqm_ci_high"] <= 50.0
    assert cell["mean"] == pytest.approx(20.0) and cell["min"] == -1.0 and cell["max"] == 51.0


def test_summarize_sources_and_order() -> None:
    df = make_table(
        models=("z", "y"), noise_probs=(0.0, 0.2), attacks={"fgsm": (0.1,)}, search=[{"a": 0.7, "b": 0.9}], n_episodes=2
    )
    table = summarize(df, n_resamples=200)
    assert "search_trial" not in set(table["source"])
    assert table["model"].tolist()[: len(table) // 2] == ["z"] * (len(table) // 2)  # order of first appearance
    assert (table["n"] == 2).all()  # the absurd search_trial episode is not in the search cell
    search = table[table["source"] == "search"]
    assert search["mean"].tolist() == pytest.approx([linear("", 0, {"a": 0.7, "b": 0.9}, 0.0, "", 0.0)] * 2)
    # per model: 9 grid points x 2 noise levels + 1 attack cell + 1 search cell
    assert len(table) == 2 * (9 * 2 + 1 + 1)
    z = table[table["model"] == "z"]
    assert z[["a", "b"]].to_numpy().tolist() == sorted(z[["a", "b"]].to_numpy().tolist())
    nominal = z[(z["a"] == 1.0) & (z["b"] == 1.0) & (z["source"] == "grid") & (z["noise_prob"] == 0.0)]
    assert nominal["mean"].tolist() == pytest.approx([130.0])


# ---------------------------------------------------------------------------------------------
# member_summary
# ---------------------------------------------------------------------------------------------


def test_member_summary_linear_two_axes() -> None:
    df = make_table(models=("m", "other"), noise_probs=(0.0, 0.3), attacks={"fgsm": (0.1,)}, search=[{"a": 0.7, "b": 0.9}])
    df = df[~((df["model"] == "other") & df["source"].isin(["search", "search_trial"]))]
    runs = member_summary(df)
    expected_columns = [
        "model",
        "member",
        "nominal_return",
        "worst_case_return",
        "worst_case_a",
        "worst_case_b",
        "vertex_worst_return",
        "normalized_auc",
        "cvar_return",
        "search_worst_return",
        "search_worst_a",
        "search_worst_b",
        "overall_worst_return",
        "nominal_std",
        "n_cells",
        "n_episodes",
    ]
    assert list(runs.columns) == expected_columns
    m = runs.iloc[0]
    assert m["model"] == "m" and m["member"] == 0
    assert m["nominal_return"] == pytest.approx(130.0)
    assert m["worst_case_return"] == pytest.approx(121.0)  # 100 + 10 * 0.5 + 20 * 0.8
    assert (m["worst_case_a"], m["worst_case_b"]) == (0.5, 0.8)
    assert m["vertex_worst_return"] == pytest.approx(121.0)
    assert m["normalized_auc"] == pytest.approx(100.0 + 10.0 * 1.25 + 20.0 * 1.0)  # R at the box's centre
    # the 2 worst of 18 noise-free grid episodes (ceil(1.8)): 120 and 122 in cell (0.5, 0.8)
    assert m["cvar_return"] == pytest.approx(121.0)
    assert m["search_worst_return"] == pytest.approx(100.0 + 7.0 + 18.0)
    assert (m["search_worst_a"], m["search_worst_b"]) == (0.7, 0.9)
    assert m["overall_worst_return"] == pytest.approx(121.0)  # the grid found worse than the search
    assert (m["n_cells"], m["n_episodes"]) == (9, 18)
    nominal = df[(df["model"] == "m") & (df["member"] == 0) & (df["source"] == "grid") & (df["noise_prob"] == 0.0)]
    nominal = nominal[(nominal["a"] == 1.0) & (nominal["b"] == 1.0)]["return"].to_numpy()
    assert m["nominal_std"] == pytest.approx(float(np.std(nominal))) and m["nominal_std"] > 0
    # the success rate counts the nominal point's episodes at or above the threshold
    low, high = sorted(nominal)
    rates = member_summary(df, success_threshold=high)
    assert rates.iloc[0]["success_rate"] == pytest.approx(0.5)
    assert member_summary(df, success_threshold=low - 1).iloc[0]["success_rate"] == 1.0
    assert "success_rate" in set(contender_summary(df, success_threshold=high)["metric"])
    assert "success_rate" not in set(contender_summary(df)["metric"])
    with pytest.raises(TypeError, match="success_threshold"):
        member_summary(df, success_threshold="high")
    other = runs.iloc[1]
    assert math.isnan(other["search_worst_return"]) and math.isnan(other["search_worst_a"])
    assert other["overall_worst_return"] == pytest.approx(121.0)


def test_member_summary_interior_dip() -> None:
    def dip(model, member, point, p, attack, eps):
        return linear(model, member, point, p, attack, eps) - 40.0 * (point["a"] == 1.0 and point["b"] == 1.2)

    m = member_summary(make_table(dip, search=[{"a": 1.5, "b": 0.85}])).iloc[0]
    assert m["worst_case_return"] == pytest.approx(134.0 - 40.0)
    assert (m["worst_case_a"], m["worst_case_b"]) == (1.0, 1.2)
    assert m["vertex_worst_return"] == pytest.approx(121.0)  # the dip is not a vertex
    # trapezoid weights: a (0.5, 1, 2) -> (1/6, 1/2, 1/3), b (0.8, 1, 1.2) -> (1/4, 1/2, 1/4)
    assert m["normalized_auc"] == pytest.approx(132.5 - 40.0 * (1 / 2) * (1 / 4))
    assert m["search_worst_return"] == pytest.approx(132.0)
    assert m["overall_worst_return"] == pytest.approx(94.0)
    lower = member_summary(make_table(search=[{"a": 0.4, "b": 0.7}])).iloc[0]  # outside the grid's box
    assert lower["overall_worst_return"] == pytest.approx(100.0 + 4.0 + 14.0)
    assert lower["worst_case_return"] == pytest.approx(121.0)


def test_member_summary_special_grids() -> None:
    no_nominal = member_summary(make_table(axes={"a": (0.5, 2.0)})).iloc[0]
    assert math.isnan(no_nominal["nominal_return"])
    assert no_nominal["normalized_auc"] == pytest.approx(100.0 + 12.5 + 20.0)
    no_axes = member_summary(make_table(axes={})).iloc[0]
    assert list(no_axes.index[:2]) == ["model", "member"] and "worst_case_a" not in no_axes.index
    for metric in ("nominal_return", "worst_case_return", "vertex_worst_return", "normalized_auc"):
        assert no_axes[metric] == pytest.approx(130.0)
    single = member_summary(make_table(axes={"a": (1.0,), "b": (0.8, 1.2)})).iloc[0]  # a single value: weight 1
    assert single["normalized_auc"] == pytest.approx(130.0)
    assert single["vertex_worst_return"] == pytest.approx(126.0)
    point = member_summary(make_table(axes={"a": (2.0,)})).iloc[0]
    assert point["normalized_auc"] == pytest.approx(140.0) == point["worst_case_return"]
    incomplete = make_table()
    incomplete = incomplete[~((incomplete["a"] == 2.0) & (incomplete["b"] == 0.8))]
    with pytest.raises(ValueError, match=r"1 missing grid cells out of 9 for model 'm' member 0 .*'a': 2\.0"):
        member_summary(incomplete)


# ---------------------------------------------------------------------------------------------
# attack_summary, contender_summary, compare
# ---------------------------------------------------------------------------------------------


def attacked(model, member, point, p, attack, eps):
    # fgsm hurts more at 0.05, pgd at 0.1
    hurt = {("fgsm", 0.05): 30.0, ("pgd", 0.05): 10.0, ("fgsm", 0.1): 40.0, ("pgd", 0.1): 60.0}.get((attack, eps), 0.0)
    return linear(model, member, point, p, "none", 0.0) - hurt + 5.0 * member


def test_attack_summary_strongest_is_the_per_eps_min() -> None:
    df = make_table(attacked, models=("m", "n"), n_members=2, attacks={"fgsm": (0.05, 0.1), "pgd": (0.05, 0.1)})
    table = attack_summary(df)
    assert list(table.columns) == list(ATTACK_COLUMNS)
    run = table[(table["model"] == "m") & (table["member"] == 1)]
    assert run[["eps", "attack"]].to_records(index=False).tolist() == [
        (0.0, "none"),
        (0.0, "strongest"),
        (0.05, "fgsm"),
        (0.05, "pgd"),
        (0.05, "strongest"),
        (0.1, "fgsm"),
        (0.1, "pgd"),
        (0.1, "strongest"),
    ]
    assert run["mean_return"].tolist() == pytest.approx([135, 135, 105, 125, 105, 95, 75, 75])
    for eps, group in table.groupby(["model", "member", "eps"]):
        kinds = group[group["attack"] != "strongest"]
        assert group.loc[group["attack"] == "strongest", "mean_return"].item() == kinds["mean_return"].min(), eps
    assert (table["n_episodes"] == 2).all()
    assert table["model"].tolist()[:16] == ["m"] * 16


def test_contender_summary_one_and_five_members() -> None:
    offsets = (0.0, 0.0, 10.0, 40.0, 100.0)

    def shifted(model, member, point, p, attack, eps):
        return attacked(model, 0, point, p, attack, eps) + (offsets[member] if model == "five" else 0.0)

    five = make_table(shifted, models=("five",), n_members=5, attacks={"fgsm": (0.05, 0.1), "pgd": (0.05, 0.1)})
    one = make_table(shifted, models=("one",), n_members=1, attacks={"fgsm": (0.05, 0.1), "pgd": (0.05, 0.1)})
    table = contender_summary(pd.concat([five, one], ignore_index=True), n_resamples=500)
    assert list(table.columns) == list(CONTENDER_COLUMNS)
    metrics = [
        "nominal_return",
        "worst_case_return",
        "vertex_worst_return",
        "overall_worst_return",
        "normalized_auc",
        "cvar_return",
        "nominal_std",
        "strongest_attack_return@eps=0.05",
        "strongest_attack_return@eps=0.1",
    ]
    assert table["metric"].tolist() == metrics * 2  # no search: no search_worst_return
    assert table["model"].tolist() == ["five"] * 9 + ["one"] * 9
    nominal = table.iloc[0]  # 130, 130, 140, 170, 230
    assert nominal["n_members"] == 5
    assert nominal["median"] == pytest.approx(140.0)
    assert nominal["iqm"] == pytest.approx((130.0 + 140.0 + 170.0) / 3)
    assert (nominal["min"], nominal["max"]) == (130.0, 230.0)
    assert nominal["median_ci_low"] <= 140.0 <= nominal["median_ci_high"]
    assert nominal["iqm_ci_low"] < nominal["iqm"] < nominal["iqm_ci_high"]
    strongest = table[(table["model"] == "five") & (table["metric"] == "strongest_attack_return@eps=0.1")].iloc[0]
    assert strongest["median"] == pytest.approx(70.0 + 10.0)
    single = table[table["model"] == "one"]
    assert (single["n_members"] == 1).all()
    # one run: no interval across runs (NaN and a note), not a zero-width one
    for column in ("median_ci_low", "median_ci_high", "iqm_ci_low", "iqm_ci_high"):
        assert single[column].isna().all(), column
    from sb3_robust.evaluation.statistics import NO_INTERVAL as NOTE

    assert (single["note"] == NO_INTERVAL).all() and NOTE == NO_INTERVAL
    assert (table.loc[table["model"] == "five", "note"] == "").all()
    assert single.iloc[0]["median"] == pytest.approx(130.0)
    with_search = contender_summary(make_table(search=[{"a": 1.0, "b": 0.9}]), n_resamples=100)
    assert "search_worst_return" in set(with_search["metric"])
    assert "strongest_attack_return@eps=0.1" not in set(with_search["metric"])  # no attack


def test_compare_overlap_and_verdict() -> None:
    def row(model, metric, centre, half):
        return {"model": model, "metric": metric, "iqm": centre, "iqm_ci_low": centre - half, "iqm_ci_high": centre + half}

    table = pd.DataFrame(
        [
            row("x", "nominal_return", 10.0, 2.0),
            row("x", "only_x", 1.0, 0.0),
            row("y", "nominal_return", 20.0, 5.0),
            row("z", "nominal_return", 11.0, 2.0),
            row("z", "worst_case_return", 0.0, 0.0),
            row("y", "worst_case_return", -3.0, 1.0),
        ]
    )
    result = compare(table)
    assert list(result.columns) == list(COMPARE_COLUMNS)
    verdicts = {(a, b, metric): v for a, b, metric, v in result[["model_a", "model_b", "metric", "verdict"]].to_numpy()}
    assert verdicts == {
        ("x", "y", "nominal_return"): "b",  # [8, 12] below [15, 25]
        ("x", "z", "nominal_return"): "overlap",  # [8, 12] and [9, 13]
        ("y", "z", "nominal_return"): "a",  # [15, 25] above [9, 13]
        ("y", "z", "worst_case_return"): "b",  # [-4, -2] below the point 0
    }
    assert result["overlap"].dtype == "boolean" and result["overlap"].tolist() == [False, True, False, False]
    touching = pd.DataFrame([row("p", "m", 0.0, 1.0), row("q", "m", 2.0, 1.0)])
    assert compare(touching)["verdict"].tolist() == ["overlap"]  # intervals sharing an end point intersect
    assert len(compare(table[table["model"] == "x"])) == 0


def test_one_run_per_contender_gives_no_interval_and_no_verdict() -> None:
    """Two contenders of one seed each, far apart: a zero-width interval would give a verdict; there is none."""

    def apart(model, member, point, p, attack, eps):
        return linear(model, member, point, p, attack, eps) + (500.0 if model == "good" else 0.0)

    contenders = contender_summary(make_table(apart, models=("plain", "good"), n_members=1), n_resamples=100)
    assert contenders["iqm_ci_low"].isna().all() and (contenders["note"] == NO_INTERVAL).all()
    result = compare(contenders)
    assert len(result) > 0 and (result["verdict"] == NO_INTERVAL).all()
    assert result["overlap"].isna().all()
    # one side with several runs is not enough: the single run still has no interval
    mixed = pd.concat(
        [make_table(apart, models=("plain",), n_members=3), make_table(apart, models=("good",), n_members=1)],
        ignore_index=True,
    )
    assert (compare(contender_summary(mixed, n_resamples=100))["verdict"] == NO_INTERVAL).all()


def test_attack_reference_is_the_attacks_own_episodes() -> None:
    """ε = 0 is the unattacked return on exactly the attack's seeds, not the grid's other episodes."""
    df = make_table(attacked, axes={"a": (1.0,)}, attacks={"fgsm": (0.05,)}, n_episodes=4)
    grid = (df["source"] == "grid").to_numpy()
    df.loc[grid & (df["episode"] >= 2).to_numpy(), "return"] = -1000.0  # grid episodes the attack did not play
    attacks = df["source"] == "attack"
    df = df[~(attacks & (df["episode"] >= 2))].reset_index(drop=True)  # the attack played episodes 0 and 1
    table = attack_summary(df)
    reference = table[table["attack"] == "none"].iloc[0]
    assert reference["n_episodes"] == 2 and reference["mean_return"] == pytest.approx(130.0)  # not (130·2 − 2000) / 4
    # explicit reference episodes (as evaluate_robustness plays them) win over the grid's
    explicit = df[df["source"] == "attack"].assign(attack="none", eps=0.0)
    explicit["return"] = [7.0, 9.0]
    table = attack_summary(pd.concat([df, explicit], ignore_index=True))
    assert table.loc[table["attack"] == "none", "mean_return"].item() == pytest.approx(8.0)
    # no unattacked episode on the attack's seeds: no reference at all rather than one over other episodes
    shifted = df.copy()
    shifted.loc[shifted["source"] == "grid", "seed"] += 100
    assert "none" not in set(attack_summary(shifted)["attack"])


def test_compare_of_contender_summary() -> None:
    def better(model, member, point, p, attack, eps):
        return linear(model, member, point, p, attack, eps) + (50.0 if model == "good" else 0.0) + member

    df = make_table(better, models=("plain", "good"), n_members=3)
    result = compare(contender_summary(df, n_resamples=200))
    returns = result[result["metric"] != "nominal_std"]
    assert set(returns["verdict"]) == {"b"} and (result["model_b"] == "good").all()
    # the same spread of returns around a higher mean
    assert result.loc[result["metric"] == "nominal_std", "verdict"].item() == "overlap"


# ---------------------------------------------------------------------------------------------
# format_table and bad inputs
# ---------------------------------------------------------------------------------------------


def test_format_table() -> None:
    text = format_table(pd.DataFrame({"model": ["m"], "value": [1.23456]}), precision=3)
    assert "1.235" in text and "model" in text


STATISTICS = [
    summarize,
    member_summary,
    contender_summary,
    attack_summary,
    parameter_columns,
]


@pytest.mark.parametrize("function", STATISTICS, ids=lambda f: f.__name__)
def test_bad_tables(function) -> None:
    df = make_table(attacks={"fgsm": (0.1,)})
    with pytest.raises(TypeError, match="df must be a pandas DataFrame"):
        function(df.to_dict())
    with pytest.raises(ValueError, match="df must contain at least one row"):
        function(df.iloc[:0])
    with pytest.raises(ValueError, match=r"df is missing the columns \['noise_mode'\]"):
        function(df.drop(columns="noise_mode"))
    with pytest.raises(TypeError, match=r"df\['member'\] must hold numbers"):
        function(df.assign(member="zero"))
    with pytest.raises(TypeError, match=r"df\['a'\] \(a parameter axis\) must hold numbers"):
        function(df.assign(a="half"))


def test_bad_arguments() -> None:
    df = make_table()
    with pytest.raises(TypeError, match=r"df\['return'\] must hold numbers"):
        summarize(df.assign(**{"return": "high"}))
    with pytest.raises(ValueError, match=r"df\['return'\] must be finite, got \[nan\]"):
        member_summary(df.assign(**{"return": np.where(np.arange(len(df)) == 3, np.nan, df["return"])}))
    with pytest.raises(ValueError, match="df has no episode with source in"):
        summarize(df.assign(source="search_trial"))
    with pytest.raises(ValueError, match="no grid episode without action noise"):
        member_summary(df.assign(noise_prob=0.5))
    with pytest.raises(ValueError, match="df has no attack episode"):
        attack_summary(df)
    with pytest.raises(ValueError, match=r"alpha must be in \(0, 1\], got 0"):
        member_summary(df, alpha=0)
    with pytest.raises(ValueError, match="alpha must be in"):
        cvar([1.0], alpha=1.5)
    with pytest.raises(TypeError, match="values must be a sequence of numbers"):
        iqm("123")
    with pytest.raises(ValueError, match="values must hold at least one value"):
        iqm([])
    with pytest.raises(ValueError, match="values must be finite"):
        cvar([1.0, np.inf])
    with pytest.raises(ValueError, match="statistic must be one of"):
        bootstrap_ci([1.0, 2.0], "trimmed")
    with pytest.raises(TypeError, match="statistic must be one of"):
        bootstrap_ci([1.0, 2.0], 3)  # type: ignore[arg-type]  # a wrong type on purpose
    with pytest.raises(ValueError, match=r"confidence must be in \(0, 1\), got 1.0"):
        bootstrap_ci([1.0, 2.0], confidence=1.0)
    with pytest.raises(ValueError, match="n_resamples must be in"):
        bootstrap_ci([1.0, 2.0], n_resamples=0)
    with pytest.raises(TypeError, match="seed must be an int"):
        bootstrap_ci([1.0, 2.0], seed=None)  # type: ignore[arg-type]  # a wrong type on purpose
    with pytest.raises(ValueError, match="contenders_table is missing the columns"):
        compare(pd.DataFrame({"model": ["x"], "metric": ["m"]}))
    with pytest.raises(TypeError, match="contenders_table must be a pandas DataFrame"):
        compare([])
    with pytest.raises(TypeError, match="precision must be an int"):
        format_table(df, precision=1.5)  # type: ignore[arg-type]  # a wrong type on purpose


# ---------------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------------


def _is_png(path) -> bool:
    return path.read_bytes()[:8] == PNG_MAGIC


def test_plots_write_pngs(tmp_path) -> None:
    one_axis = make_table(models=("m", "n"), n_members=3, axes={"body_mass": (0.5, 1.0, 2.0)}, noise_probs=(0.0, 0.5))
    two_axes = make_table(
        models=("m", "n"), axes={"a": (0.5, 1.0, 2.0), "b": (0.8, 1.2)}, noise_probs=(0.0, 0.5), noise_modes=("pr", "nr")
    )
    attacks = make_table(attacked, models=("m", "n"), n_members=2, attacks={"fgsm": (0.05, 0.1), "pgd": (0.05, 0.1)})
    written = [
        plot_parameter_curves(one_axis, tmp_path / "curve1.png", env_id="Hopper-v5"),
        plot_parameter_curves(two_axes, tmp_path / "sub" / "curve2.png", title="two axes"),
        plot_heatmap(two_axes, tmp_path / "heat_ab.png", "a", "b"),
        plot_heatmap(two_axes, tmp_path / "heat_noise.png", "b", "noise_prob", env_id="Hopper-v5"),
        plot_noise_heatmap(one_axis, str(tmp_path / "noise.png")),
        plot_attack_curves(attacks, tmp_path / "attacks.png", env_id="Hopper-v5"),
    ]
    for path in written:
        assert _is_png(path), path
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == sorted(p.name for p in written)  # no temp left


def test_plots_reject_bad_arguments(tmp_path) -> None:
    df = make_table(axes={"a": (0.5, 1.0), "b": (1.0, 2.0)}, noise_probs=(0.0, 0.5))
    with pytest.raises(TypeError, match="path must be a file path"):
        plot_parameter_curves(df, 3)  # type: ignore[arg-type]  # a wrong type on purpose
    with pytest.raises(TypeError, match="env_id must be a string"):
        plot_parameter_curves(df, tmp_path / "x.png", env_id=5)  # type: ignore[arg-type]  # a wrong type on purpose
    with pytest.raises(TypeError, match="title must be a string"):
        plot_parameter_curves(df, tmp_path / "x.png", title=["t"])  # type: ignore[arg-type]  # a wrong type on purpose
    with pytest.raises(ValueError, match="df has no parameter axis"):
        plot_parameter_curves(make_table(axes={}), tmp_path / "x.png")
    with pytest.raises(TypeError, match="df must be a pandas DataFrame"):
        plot_parameter_curves(None, tmp_path / "x.png")
    with pytest.raises(ValueError, match=r"x must be one of the parameter axes \['a', 'b'\], got 'c'"):
        plot_heatmap(df, tmp_path / "x.png", "c", "b")
    with pytest.raises(ValueError, match="y must be 'noise_prob' or one of the parameter axes"):
        plot_heatmap(df, tmp_path / "x.png", "a", "eps")
    with pytest.raises(ValueError, match="y must differ from x"):
        plot_heatmap(df, tmp_path / "x.png", "a", "a")
    with pytest.raises(TypeError, match="x must be a string"):
        plot_heatmap(df, tmp_path / "x.png", 1, "b")  # type: ignore[arg-type]  # a wrong type on purpose
    with pytest.raises(ValueError, match="df has no attack episode"):
        plot_attack_curves(df, tmp_path / "x.png")
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(ValueError, match=r"path \(its folder\) must be a folder"):
        plot_attack_curves(make_table(attacks={"fgsm": (0.1,)}), blocker / "y.png")
    assert not list(tmp_path.glob("*.png"))  # nothing written


def test_cvar_tail_fraction_and_its_former_name() -> None:
    # One name per meaning: ``tail`` is the fraction 1 − α of the worst returns (α, the confidence level, is
    # sb3_robust.common.risk's); the former keyword ``alpha`` (the same tail fraction) still works, with a warning
    sample = np.arange(10.0)
    assert cvar(sample, 0.2) == cvar(sample, tail=0.2) == 0.5
    with pytest.warns(DeprecationWarning, match="tail"):
        assert cvar(sample, alpha=0.2) == 0.5
    with pytest.raises(ValueError, match="tail"):
        cvar(sample, tail=0.0)


def test_report_success_rates_per_cell(tmp_path) -> None:
    """With a success threshold and a ranged axis, the report has the success rate of every cell and its curves."""
    from sb3_robust.evaluation import write_report

    df = make_table(models=("m", "other"), n_members=3, axes={"a": (0.5, 1.0, 1.5)})
    # linear: 100 + 10 a + 20 ± 1, so the threshold 130 is passed by both episodes at a = 1.5 (134, 136), by one at
    # a = 1.0 (129, 131) and by none at a = 0.5
    paths = write_report(df, tmp_path, env_id="Test-v0", success_threshold=130.0)
    table = pd.read_csv(paths["success_per_cell"])
    rates = table[table["model"] == "m"].set_index("a")["iqm"]
    assert rates.to_dict() == {0.5: 0.0, 1.0: 0.5, 1.5: 1.0}
    assert paths["success_curves"].is_file() and paths["success_curves"].name == "robustness_success_curves.png"
    members = pd.read_csv(paths["per_member"])
    assert (members["success_rate"] == 0.5).all()  # at the nominal point a = 1.0
    assert "success_per_cell" not in write_report(df, tmp_path / "plain", env_id="Test-v0")


def test_success_rate_from_the_envs_own_success_column(tmp_path) -> None:
    """Without a threshold, an env that reports ``info["is_success"]`` (the table's ``success`` column) gives the
    success rates; a threshold, when given, decides instead; a column with a missing report gives none."""
    from sb3_robust.evaluation import write_report

    df = make_table(models=("m",), n_members=2, axes={"a": (0.5, 1.0, 1.5)}, n_episodes=4)
    df["success"] = (df["a"] * (1 + df["episode"]) >= 2.0).astype(float)  # at a = 1: episodes 1, 2, 3 succeed
    runs = member_summary(df)
    assert runs["success_rate"].tolist() == [0.75, 0.75]
    assert member_summary(df, success_threshold=1e9)["success_rate"].tolist() == [0.0, 0.0]
    paths = write_report(df, tmp_path, env_id="Test-v0")
    rates = pd.read_csv(paths["success_per_cell"]).set_index("a")["iqm"]
    assert rates.to_dict() == {0.5: 0.25, 1.0: 0.75, 1.5: 0.75}
    unreported = df.assign(success=np.where(df["episode"] == 0, np.nan, df["success"]))
    assert "success_rate" not in member_summary(unreported).columns
    assert "success_per_cell" not in write_report(unreported, tmp_path / "unreported", env_id="Test-v0")
