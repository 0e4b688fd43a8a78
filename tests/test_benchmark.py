"""
``sb3-robust benchmark``: study specs checked up front (a table of bad specs, one line each), a study run once
(every cell COMPLETE exactly once), a rerun that trains nothing, the report, and, marked ``crash``: workers and
launchers SIGKILLed mid-cell on the journal file and on PostgreSQL, the cells retried once, and the same report as a
one-worker run.
"""

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import optuna
import pandas as pd
import pytest
import yaml
from optuna.trial import TrialState

from sb3_robust.benchmark import SpecError, load_spec, parse_spec
from sb3_robust.benchmark.cells import training_key
from sb3_robust.benchmark.cli import main as benchmark
from sb3_robust.benchmark.study import CELL_PARAM, INFO_ATTR, completed, open_study
from sb3_robust.zoo.options import TuningOptions
from sb3_robust.zoo.tuning import WORKER_ATTR

NET = "dict(net_arch=[16])"


def tiny_spec(**changes: Any) -> dict[str, Any]:
    """Two contenders x one env x three seeds at a few hundred steps."""
    spec: dict[str, Any] = {
        "name": "tiny",
        "envs": ["Pendulum-v1"],
        "seeds": [0, 1, 2],
        "budget": 300,
        "contenders": [
            {"name": "ddpg", "algo": "ddpg", "hyperparams": {"learning_starts": 100, "batch_size": 32, "policy_kwargs": NET}},
            {"name": "td3", "algo": "td3", "hyperparams": {"learning_starts": 100, "batch_size": 32, "policy_kwargs": NET}},
        ],
        "evaluation": {"episodes": 2, "params": {"m": [0.5, 1.0, 2.0]}},
    }
    spec.update(changes)
    return spec


def write_spec(folder: Path, spec: dict[str, Any], name: str = "spec.yml") -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def run_cli(*argv: str) -> int:
    """``sb3-robust benchmark ARGV`` in this process; its exit status."""
    try:
        benchmark(list(argv))
    except SystemExit as exit_:
        return int(exit_.code or 0)
    return 0


def study_of(spec_path: Path, out: Path, storage: str | None = None) -> optuna.Study:
    return open_study(load_spec(spec_path), storage, out, TuningOptions())


def complete_counts(study: optuna.Study) -> dict[str, int]:
    counts: dict[str, int] = {}
    for trial in study.get_trials(states=(TrialState.COMPLETE,)):
        counts[trial.params[CELL_PARAM]] = counts.get(trial.params[CELL_PARAM], 0) + 1
    return counts


def contenders_table(out: Path, folder: str = "report") -> pd.DataFrame:
    return pd.read_csv(out / folder / "Pendulum-v1" / "main" / "benchmark_contenders.csv")


# --- bad specs: one line each, before anything trains --------------------------------------------------------------


def _contender(**changes: Any) -> list[dict[str, Any]]:
    return [{**tiny_spec()["contenders"][0], **changes}]


BAD_SPECS = {
    "unknown contender": (dict(contenders=_contender(algo="ddpgg")), "contenders[0].algo: unknown zoo key 'ddpgg'"),
    "unknown env": (dict(envs=["Pendulum-v9"]), "envs[0].id: unknown env 'Pendulum-v9'"),
    "empty seeds": (dict(seeds=[]), "seeds must contain at least 1 value"),
    "axis not on the env": (dict(evaluation={"params": {"body_mass": [1.0, 2.0]}}), "evaluation.params on Pendulum-v1"),
    "budget 0": (dict(budget=0), "budget must be"),
    "duplicate contenders": (
        dict(contenders=[*_contender(), *_contender()]),
        "contenders[1].name: two contenders are named 'ddpg'",
    ),
    "unknown key": (dict(episodes=3), "the spec: unknown key 'episodes'"),
    "unknown evaluation key": (dict(evaluation={"episode": 3}), "evaluation: unknown key 'episode'"),
    "unknown hyperparameter": (
        dict(contenders=_contender(hyperparams={"learning_rat": 1e-3})),
        "contenders[0].hyperparams: unknown key 'learning_rat'",
    ),
    "budget in hyperparams": (dict(contenders=_contender(hyperparams={"n_timesteps": 10})), "set budget instead"),
    "recipe of another algorithm": (dict(contenders=_contender(recipe="tessler_pr")), "'tessler_pr' is a recipe of 'ar_ddpg'"),
    "unknown recipe": (dict(contenders=_contender(recipe="nope")), "contenders[0].recipe: unknown recipe 'nope'"),
    "unknown wrapper": (
        dict(contenders=_contender(wrappers=["sb3_robust.wrappers.Nope"])),
        "no wrapper 'sb3_robust.wrappers.Nope'",
    ),
    "evaluation seeds hold a training seed": (dict(seeds=[10_001]), "hold the training seed 10001"),
    "pack_seeds with an unstacked algorithm": (
        dict(pack_seeds=True, contenders=_contender(algo="gamid_td3", hyperparams={})),
        "pack_seeds trains",
    ),
    "negative seed": (dict(seeds=[0, -1]), "seeds[1] must be"),
    "duplicate seeds": (dict(seeds=[0, 0]), "seeds must not contain duplicates"),
    "bad attack": (dict(evaluation={"attacks": {"kinds": ["fgsmm"], "eps": [0.1]}}), "evaluation.attacks.kinds"),
    "search without a box": (dict(evaluation={"search": True}), "the worst-case search needs a box"),
    "bad name": (dict(name="a/b"), "name must be letters"),
    "env listed twice": (dict(envs=["Pendulum-v1", "Pendulum-v1"]), "envs: 'Pendulum-v1' is listed twice"),
    "evaluation and evaluations": (dict(evaluations={"a": {}}), "give evaluation (one) or evaluations"),
    "unknown reference": (dict(reference="lqr"), "reference: 'lqr' is not a contender"),
    "a policy with an algo": (
        dict(contenders=_contender(policy="sb3_robust.envs.double_integrator:optimal_predictor")),
        "a policy is not trained: 'algo' does not apply to it",
    ),
    "a policy that does not import": (dict(contenders=[{"name": "p", "policy": "sb3_robust:nope"}]), "no policy factory"),
    "neither algo nor policy": (dict(contenders=[{"name": "p"}]), "give algo (a zoo key to train) or policy"),
    "curves with packed seeds": (dict(pack_seeds=True, training={"eval_freq": 100}), "training.eval_freq: the learning"),
    "discount 0": (dict(evaluation={"discount": 0}), "evaluation.discount must be"),
    "batch_size 0": (dict(evaluation={"batch_size": 0}), "evaluation.batch_size must be"),
    "success threshold text": (dict(evaluation={"success_threshold": "goal"}), "evaluation.success_threshold must be"),
    "evaluation reference unknown": (
        dict(evaluation={"reference": "lqr"}),
        "evaluations.main.reference: 'lqr' is not a contender",
    ),
    "policy kwargs of a trained contender": (
        dict(contenders=[{"name": "ddpg", "algo": "ddpg", "policy_kwargs": {"alpha": 0.1}}]),
        "contenders[0].policy_kwargs: the keyword arguments of a fixed policy's factory",
    ),
    "bad evaluation name": (dict(evaluation=None, evaluations={"a b": {}}), "evaluations must be letters"),
}


@pytest.mark.parametrize("case", list(BAD_SPECS))
def test_bad_spec_is_one_line_before_anything_trains(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    changes, expected = BAD_SPECS[case]
    path = write_spec(tmp_path, tiny_spec(**changes))
    out = tmp_path / "out"
    assert run_cli(str(path), "--out", str(out)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert expected in err, err
    assert not out.exists()  # no study, no folder: nothing trained


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--n-workers", "0"], "argument --n-workers: must be >= 1, got 0"),
        (["--max-retry", "-1"], "argument --max-retry: must be >= 0, got -1"),
        (["--heartbeat-interval", "5", "--grace-period", "5"], "argument --grace-period: must be longer"),
        (["--storage", "sqlite:///x.db", "--n-workers", "2"], "SQLite is not for parallel workers"),
        (["--storage", "study.txt"], "is neither a journal file"),
        (["--n-workers", "two"], "argument --n-workers: invalid int value: 'two'"),
    ],
)
def test_bad_arguments_are_one_line(
    argv: list[str], expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = write_spec(tmp_path, tiny_spec())
    assert run_cli(str(spec), "--out", str(tmp_path / "out"), *argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert not (tmp_path / "out" / "cells").exists()


DOES_NOT_BUILD = {
    "a wrapper's argument": (
        {"name": "ddpg", "algo": "ddpg", "wrappers": [{"sb3_robust.wrappers.ParameterRandomizationWrapper": {"scale": 2}}]},
        "contenders[0] (ddpg) on Pendulum-v1 does not build: TypeError: ParameterRandomizationWrapper.__init__() got an "
        "unexpected keyword argument 'scale'",
    ),
    "a hyperparameter's value": (
        {"name": "ar", "algo": "ar_ddpg", "hyperparams": {"alpha": 2.0}},
        "contenders[0] (ar) on Pendulum-v1 does not build: alpha must be in [0, 1], got 2.0",
    ),
    "a policy for another env": (
        {"name": "lqr", "policy": "sb3_robust.envs.double_integrator:optimal_predictor"},
        "contenders[0] (lqr) on Pendulum-v1 does not build: TypeError: optimal_predictor needs a DoubleIntegratorEnv",
    ),
}


@pytest.mark.parametrize("case", list(DOES_NOT_BUILD))
def test_a_contender_that_does_not_build_is_one_line_before_anything_trains(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    contender, expected = DOES_NOT_BUILD[case]
    path = write_spec(tmp_path, tiny_spec(seeds=[0], contenders=[contender]))
    assert run_cli("check", str(path)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    out = tmp_path / "out"
    assert run_cli(str(path), "--out", str(out)) == 2
    assert expected in capsys.readouterr().err
    assert not study_of(path, out).trials and not (out / "cells").exists()  # nothing trained


def test_a_key_written_twice_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "spec.yml"
    path.write_text(yaml.safe_dump(tiny_spec(), sort_keys=False) + "budget: 400\n")
    with pytest.raises(SpecError, match="the key 'budget' is written twice"):
        load_spec(path)


def test_missing_and_broken_spec_files(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="cannot read the spec"):
        load_spec(tmp_path / "none.yml")
    (tmp_path / "bad.yml").write_text("envs: [\n")
    with pytest.raises(SpecError, match="is not YAML"):
        load_spec(tmp_path / "bad.yml")
    with pytest.raises(SpecError, match="the spec must be a mapping"):
        parse_spec(["envs"])


def test_the_hash_ignores_layout_and_a_changed_spec_is_a_new_study(tmp_path: Path) -> None:
    first = load_spec(write_spec(tmp_path, tiny_spec(), "a.yml"))
    text = "# a comment\n" + yaml.safe_dump(tiny_spec(), sort_keys=True, default_flow_style=True)
    (tmp_path / "b.yml").write_text(text)
    assert load_spec(tmp_path / "b.yml").hash == first.hash
    assert load_spec(write_spec(tmp_path, tiny_spec(budget=400), "c.yml")).study_name != first.study_name
    assert [cell.id for cell in first.cells()][:2] == ["ddpg:Pendulum-v1:0", "ddpg:Pendulum-v1:1"]
    packed = parse_spec(tiny_spec(pack_seeds=True))
    assert [cell.id for cell in packed.cells()] == ["ddpg:Pendulum-v1:0-1-2", "td3:Pendulum-v1:0-1-2"]


def test_check_lists_the_cells(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli("check", str(write_spec(tmp_path, tiny_spec()))) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("tiny: 6 cells")
    assert "  td3:Pendulum-v1:2 (300 steps)" in lines


# --- one machine, one worker --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The tiny study run by one worker, in this process."""
    folder = tmp_path_factory.mktemp("one_worker")
    spec = write_spec(folder, tiny_spec())
    out = folder / "out"
    assert run_cli(str(spec), "--out", str(out)) == 0
    return spec, out


@pytest.mark.xdist_group("benchmark_one_worker")
def test_every_cell_completes_once_and_the_report_has_every_part(one_worker: tuple[Path, Path]) -> None:
    spec, out = one_worker
    study = study_of(spec, out)
    assert complete_counts(study) == {cell.id: 1 for cell in load_spec(spec).cells()}
    assert not study.get_trials(states=(TrialState.FAIL, TrialState.RUNNING, TrialState.WAITING))
    from sb3_robust.evaluation.report import source_commit

    assert all(t.user_attrs[INFO_ATTR]["source"] == source_commit() for t in study.get_trials())  # the code of each cell
    contenders = contenders_table(out)
    nominal = contenders[contenders["metric"] == "nominal_return"].set_index("model")
    assert list(nominal.index) == ["ddpg", "td3"]
    assert (nominal["n_members"] == 3).all()
    assert (nominal["iqm_ci_low"] <= nominal["iqm"]).all() and (nominal["iqm"] <= nominal["iqm_ci_high"]).all()
    report = out / "report"
    for name in ("summary.md", "summary.json", "spec.yml", "Pendulum-v1/main/benchmark_parameter_curves.png"):
        assert (report / name).is_file(), name
    summary = (report / "summary.md").read_text()
    assert f"sb3-robust benchmark {spec} --out {out}" in summary
    assert "| ddpg | 3 | " in summary and "| td3 | 3 | " in summary
    # the wall time spans the cells: at least the longest one, at most all of them one after the other (one worker)
    record = json.loads((report / "summary.json").read_text())
    seconds = [c["train_seconds"] + c["eval_seconds"] for c in record["cells"]]
    assert max(seconds) <= record["wall_seconds"] <= sum(seconds) + 60
    assert "- wall time: " in summary
    comparison = [line for line in summary.splitlines() if line.startswith("- nominal: ")]
    assert len(comparison) == 1 and "ddpg" in comparison[0] and "td3" in comparison[0]
    # the episodes: each seed's model its own member, evaluated on the evaluation seeds
    episodes = pd.read_csv(report / "Pendulum-v1" / "main" / "benchmark_episodes.csv")
    assert sorted(episodes["member"].unique()) == [0, 1, 2]
    assert episodes["seed"].min() == 10_000
    assert len(episodes) == 2 * 3 * 3 * 2  # contenders x seeds x masses x episodes


@pytest.mark.xdist_group("benchmark_one_worker")
def test_a_rerun_of_a_finished_study_trains_nothing(one_worker: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    spec, out = one_worker
    models = sorted(out.glob("cells/*/*/*/train/*/*/*.zip"))
    assert len(models) == 6
    stamps = [path.stat().st_mtime_ns for path in models]
    n_trials = len(study_of(spec, out).trials)
    assert run_cli(str(spec), "--out", str(out)) == 0
    printed = capsys.readouterr().out
    assert "all 6 cells of 'tiny' are finished: nothing to train" in printed
    assert f"the report of these cells is in {out / 'report'}" in printed
    assert len(study_of(spec, out).trials) == n_trials
    assert [path.stat().st_mtime_ns for path in models] == stamps
    assert not (out / "report_2").exists()


@pytest.mark.xdist_group("benchmark_one_worker")
def test_report_never_replaces_an_earlier_one_silently(one_worker: tuple[Path, Path]) -> None:
    spec, out = one_worker
    before = (out / "report" / "summary.json").read_text()
    assert run_cli("report", str(spec), "--out", str(out)) == 0
    assert (out / "report" / "summary.json").read_text() == before
    pd.testing.assert_frame_equal(contenders_table(out, "report_2"), contenders_table(out))
    assert run_cli("report", str(spec), "--out", str(out), "--overwrite") == 0
    assert not (out / "report_3").exists()


def test_an_unfinished_study_needs_resume_and_its_report_names_the_missing_cells(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = write_spec(tmp_path, tiny_spec(budget=200, seeds=[0]))
    out = tmp_path / "out"
    study = study_of(spec, out)
    study.enqueue_trial({CELL_PARAM: "ddpg:Pendulum-v1:0"})  # a study with a trial and no finished cell
    assert run_cli("report", str(spec), "--out", str(out)) == 2
    err = capsys.readouterr().err
    assert "2 of 2 cells are not finished: ddpg:Pendulum-v1:0; td3:Pendulum-v1:0" in err
    assert run_cli(str(spec), "--out", str(out)) == 2
    assert "has 0 of 2 cells finished; --resume finishes the missing ones" in capsys.readouterr().err
    assert run_cli(str(spec), "--out", str(out), "--resume") == 0
    assert complete_counts(study_of(spec, out)) == {"ddpg:Pendulum-v1:0": 1, "td3:Pendulum-v1:0": 1}


def test_resume_queues_an_interrupted_cell_again(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = write_spec(tmp_path, tiny_spec(budget=200, seeds=[0]))
    out = tmp_path / "out"
    study = study_of(spec, out)
    study.enqueue_trial({CELL_PARAM: "td3:Pendulum-v1:0"})
    trial = study.ask()  # as a Ctrl-C leaves it: FAIL, with no error of its own and no retry
    trial.suggest_categorical(CELL_PARAM, [c.id for c in load_spec(spec).cells()])
    study.tell(trial, state=TrialState.FAIL)
    assert run_cli(str(spec), "--out", str(out), "--resume") == 0
    assert "queued again: td3:Pendulum-v1:0" in capsys.readouterr().out
    assert complete_counts(study_of(spec, out)) == {"ddpg:Pendulum-v1:0": 1, "td3:Pendulum-v1:0": 1}


def test_a_failing_cell_is_reported_and_queued_again_by_resume(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # batch_size 0 passes the spec (a key DDPG has) and diverges at the first gradient step. A new study's dry run
    # catches it (test_a_contender_that_does_not_build_...); here the study has a trial already, as a study resumed
    # after its code changed would, so the cell runs and fails
    bad = {"name": "bad", "algo": "ddpg", "hyperparams": {"batch_size": 0, "policy_kwargs": NET}}
    spec = write_spec(tmp_path, tiny_spec(budget=200, seeds=[0], contenders=[tiny_spec()["contenders"][0], bad]))
    out = tmp_path / "out"
    study_of(spec, out).enqueue_trial({CELL_PARAM: "ddpg:Pendulum-v1:0"})
    assert run_cli(str(spec), "--out", str(out), "--resume") == 1
    assert "1 cell(s) not finished: bad:Pendulum-v1:0" in capsys.readouterr().err
    assert run_cli("report", str(spec), "--out", str(out)) == 2
    assert "bad:Pendulum-v1:0 (failed: " in capsys.readouterr().err
    assert run_cli(str(spec), "--out", str(out), "--resume") == 1
    assert "cells that failed or were interrupted, queued again: bad:Pendulum-v1:0" in capsys.readouterr().out
    study = study_of(spec, out)
    assert complete_counts(study) == {"ddpg:Pendulum-v1:0": 1}
    failed = [t for t in study.get_trials(states=(TrialState.FAIL,)) if t.params.get(CELL_PARAM) == "bad:Pendulum-v1:0"]
    assert len(failed) == 2 and all("error" in t.user_attrs for t in failed)  # run, then queued again and run


def test_recipes_wrappers_and_packed_seeds_train(tmp_path: Path) -> None:
    """A recipe with its own class (SplitRateDDPG), a training wrapper, and MultiSeed's packed seeds."""
    contenders = [
        {
            "name": "ddpg_split",
            "algo": "ddpg",
            "recipe": "tessler_ddpg",
            "hyperparams": {"learning_starts": 50, "policy_kwargs": NET},
        },
        {
            "name": "td3_packed_mass",
            "algo": "td3",
            "hyperparams": {"learning_starts": 50, "batch_size": 16, "policy_kwargs": NET},
            "wrappers": [{"sb3_robust.wrappers.ParameterRandomizationWrapper": {"scale_ranges": {"m": [0.5, 2.0]}}}],
        },
    ]
    spec = write_spec(tmp_path, tiny_spec(budget=150, seeds=[0, 1], contenders=contenders, pack_seeds=False))
    out = tmp_path / "out"
    assert run_cli(str(spec), "--out", str(out)) == 0
    from sb3_robust.recipes import SplitRateDDPG

    model = SplitRateDDPG.load(next(out.glob("cells/ddpg_split/*/seed_0-*/train/ddpg/*/Pendulum-v1.zip")))
    assert model.actor_learning_rate == 1e-4 and model.batch_size == 128
    config = yaml.safe_load(next(out.glob("cells/td3_packed_mass/*/seed_0-*/config.yml")).read_text())
    assert config["Pendulum-v1"]["env_wrapper"] == contenders[1]["wrappers"]
    packed = write_spec(tmp_path, tiny_spec(budget=150, seeds=[0, 1], contenders=contenders[1:], pack_seeds=True), "p.yml")
    assert run_cli(str(packed), "--out", str(tmp_path / "packed")) == 0
    (trial,) = study_of(packed, tmp_path / "packed").get_trials(states=(TrialState.COMPLETE,))
    assert trial.user_attrs[INFO_ATTR]["seeds"] == [0, 1]
    # return against compute: the packed cell's training seconds shared equally between its two seeds
    compute = pd.read_csv(tmp_path / "packed" / "report" / "Pendulum-v1" / "main" / "benchmark_compute.csv")
    assert compute["seed"].tolist() == [0, 1]
    assert compute["train_seconds"].tolist() == pytest.approx([trial.user_attrs[INFO_ATTR]["train_seconds"] / 2] * 2)
    assert len(list((tmp_path / "packed").glob("cells/*/*/seeds_0-1-*/train/td3/*/seed_*/Pendulum-v1.zip"))) == 2


def test_pruning_rounds_reach_the_report(tmp_path: Path) -> None:
    """AEAP's pruning rounds, saved with each model, go into the trial and the report's ``pruning.csv``."""
    aeap = {
        "name": "aeap",
        "algo": "aeap",
        "hyperparams": {"learning_starts": 50, "batch_size": 16, "policy_kwargs": NET, "prune_interval": 100},
    }
    spec = write_spec(tmp_path, tiny_spec(budget=300, seeds=[0, 1], contenders=[aeap], evaluation={"episodes": 1}))
    out = tmp_path / "out"
    assert run_cli(str(spec), "--out", str(out)) == 0
    from sb3_robust import AEAP

    pruning = pd.read_csv(out / "report" / "Pendulum-v1" / "pruning.csv")
    for seed in (0, 1):
        history = AEAP.load(next(out.glob(f"cells/aeap/*/seed_{seed}-*/train/aeap/*/Pendulum-v1.zip"))).pruning_history
        rows = pruning[pruning["seed"] == seed]
        assert len(history) >= 2 and rows["timestep"].tolist() == [record["timestep"] for record in history]
        assert [json.loads(active) for active in rows["active"]] == [record["active"] for record in history]
        assert rows["n_active"].tolist() == [len(record["active"]) for record in history]
    assert (
        "Pruning rounds: `Pendulum-v1/pruning.csv`; active actors at the end, per seed: aeap "
        in (out / "report" / "summary.md").read_text()
    )


def test_fixed_policy_reference_named_evaluations_and_learning_curves(tmp_path: Path) -> None:
    """The double integrator's LQR optimum as a fixed-policy reference, discounted returns, two evaluations."""
    ddpg = {"name": "ddpg", "algo": "ddpg", "hyperparams": {"learning_starts": 100, "batch_size": 32, "policy_kwargs": NET}}
    lqr = {"name": "lqr", "policy": "sb3_robust.envs.double_integrator:optimal_predictor"}
    spec = tiny_spec(
        envs=[{"id": "DoubleIntegrator-v0", "env_kwargs": {"truncate_state_norm": 3.0}}],
        seeds=[0, 1],
        budget=400,
        contenders=[ddpg, lqr],
        reference="lqr",
        training={"eval_freq": 200, "eval_episodes": 2},
        evaluation=None,
        evaluations={
            "cost": {"episodes": 4, "discount": 0.99, "env_kwargs": {"truncate_state_norm": None}, "success_threshold": -1},
            "dt": {"episodes": 2, "params": {"dt": [0.5, 1.0]}},
        },
    )
    path = write_spec(tmp_path, spec)
    assert [cell.id for cell in load_spec(path).cells()] == [
        "ddpg:DoubleIntegrator-v0:0",
        "ddpg:DoubleIntegrator-v0:1",
        "lqr:DoubleIntegrator-v0:policy",
    ]
    out = tmp_path / "out"
    assert run_cli(str(path), "--out", str(out)) == 0
    infos = [trial.user_attrs[INFO_ATTR] for trial in study_of(path, out).get_trials(states=(TrialState.COMPLETE,))]
    assert sorted(info["trained"] for info in infos) == [0, 400, 400]  # the steps each model made; the policy none
    # return against compute: the trained runs only (the fixed policy has no training time), each with its own
    compute = pd.read_csv(out / "report" / "DoubleIntegrator-v0" / "cost" / "benchmark_compute.csv")
    assert compute["model"].tolist() == ["ddpg", "ddpg"] and compute["seed"].tolist() == [0, 1]
    seconds = sorted(info["train_seconds"] for info in infos if info["trained"])
    assert sorted(compute["train_seconds"]) == pytest.approx(seconds)
    per_member = pd.read_csv(out / "report" / "DoubleIntegrator-v0" / "cost" / "benchmark_per_member.csv")
    ddpg_members = per_member[per_member["model"] == "ddpg"].sort_values("member")
    assert compute["nominal_return"].tolist() == pytest.approx(ddpg_members["nominal_return"].tolist())
    assert (out / "report" / "DoubleIntegrator-v0" / "cost" / "benchmark_compute.png").is_file()
    report = out / "report" / "DoubleIntegrator-v0"
    reference = pd.read_csv(report / "cost" / "benchmark_reference.csv").set_index("model")
    assert reference.loc["lqr", "iqm"] == pytest.approx(1.0)
    assert reference.loc["ddpg", "n_members"] == 2 and reference.loc["ddpg", "iqm"] > 1.0  # 400 steps: worse than LQR
    episodes = pd.read_csv(report / "cost" / "benchmark_episodes.csv")
    lqr_episodes = episodes[episodes["model"] == "lqr"]
    assert len(lqr_episodes) == 4 and (lqr_episodes["episode_length"] == 200).all()  # not truncated
    from sb3_robust.envs.double_integrator import optimal_predictor
    from sb3_robust.evaluation import evaluate_robustness

    direct = evaluate_robustness(
        {"lqr": optimal_predictor("DoubleIntegrator-v0")}, "DoubleIntegrator-v0", n_episodes=4, seed=10_000, discount=0.99
    )
    assert lqr_episodes["return"].tolist() == pytest.approx(direct["return"].tolist(), rel=1e-12)
    assert set(pd.read_csv(report / "dt" / "benchmark_episodes.csv")["dt"]) == {0.5, 1.0}
    curves = pd.read_csv(report / "learning_curves.csv")
    assert sorted(curves["timesteps"].unique()) == [200, 400] and sorted(curves["seed"].unique()) == [0, 1]
    assert (report / "learning_curves.png").is_file()
    summary = (out / "report" / "summary.md").read_text()
    assert "### cost" in summary and "### dt" in summary and "nominal / lqr's" in summary
    assert "returns discounted by 0.99" in summary
    assert "Training time per run, minutes: ddpg " in summary and "benchmark_compute.png" in summary
    # the episodes that cost at most 1 are the successes; the spread of the returns is reported beside them
    contenders = pd.read_csv(report / "cost" / "benchmark_contenders.csv").set_index(["model", "metric"])
    rate = float((lqr_episodes["return"] >= -1).mean())
    assert contenders.loc[("lqr", "success_rate"), "iqm"] == pytest.approx(rate)
    assert contenders.loc[("lqr", "nominal_std"), "iqm"] == pytest.approx(float(lqr_episodes["return"].std(ddof=0)))
    assert "success_rate" not in set(pd.read_csv(report / "dt" / "benchmark_contenders.csv")["metric"])
    assert "an episode returning at least -1 is a success" in summary


def test_discounted_return_is_the_discounted_sum() -> None:
    from sb3_robust.evaluation import evaluate_robustness

    class Left:
        def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
            return 0, state

    df = evaluate_robustness({"left": Left()}, "CartPole-v1", n_episodes=3, discount=0.9)
    expected = [(1 - 0.9**length) / (1 - 0.9) for length in df["episode_length"]]  # reward 1 per step
    assert df["return"].tolist() == pytest.approx(expected)
    with pytest.raises(ValueError, match="discount must be in"):
        evaluate_robustness({"left": Left()}, "CartPole-v1", n_episodes=1, discount=1.5)


# --- workers and launchers killed (crash) -------------------------------------------------------------------------


def launcher(spec: Path, out: Path, *extra: str) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "sb3_robust.zoo.cli", "benchmark", str(spec), "--out", str(out), *extra]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _worker_mid_cell(study: optuna.Study, out: Path, timeout: float = 90.0) -> tuple[int, str]:
    """A worker pid whose cell is training (its run folder exists, its model does not), and that cell."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for trial in study.get_trials(states=(TrialState.RUNNING,)):
            worker, cell = trial.user_attrs.get(WORKER_ATTR), trial.params.get(CELL_PARAM)
            if worker is None or cell is None:
                continue
            contender, env, seed = cell.split(":")
            runs = list(out.glob(f"cells/{contender}/{env}/seed_{seed}-*/train/*/{env}_*"))
            if runs and not any((run / f"{env}.zip").exists() for run in runs):
                return int(worker.rsplit(":", 1)[1]), cell
        time.sleep(0.05)
    raise AssertionError("no worker was seen mid-cell")


def _check_killed_worker_study(spec: Path, out: Path, storage: str | None, extra: tuple[str, ...]) -> tuple[str, Any]:
    process = launcher(spec, out, "--n-workers", "2", *extra)
    study = study_of(spec, out, storage)
    pid, cell = _worker_mid_cell(study, out)
    os.kill(pid, signal.SIGKILL)
    output = process.communicate(timeout=180)[0]
    assert process.returncode == 0, output
    assert "killed by SIGKILL" in output and "started again" in output
    counts = complete_counts(study)
    assert counts == {c.id: 1 for c in load_spec(spec).cells()}  # every cell COMPLETE exactly once
    failed = [t for t in study.get_trials(states=(TrialState.FAIL,)) if t.params.get(CELL_PARAM) == cell]
    assert len(failed) == 1  # the killed trial, failed as stale ...
    assert completed(study)[cell].number > failed[0].number  # ... and its retry completed the cell
    summary = json.loads((out / "report" / "summary.json").read_text())
    assert {c["cell"]: c["failed_trials"] for c in summary["cells"]} == {
        c.id: int(c.id == cell) for c in load_spec(spec).cells()
    }
    return cell, study


@pytest.fixture
def kill_spec(tmp_path: Path) -> Path:
    return write_spec(tmp_path, tiny_spec(budget=2500))


@pytest.fixture(scope="module")
def kill_reference(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    """The kill tests' spec run by one worker: the report they must equal."""
    folder = tmp_path_factory.mktemp("kill_reference")
    out = folder / "out"
    assert run_cli(str(write_spec(folder, tiny_spec(budget=2500))), "--out", str(out)) == 0
    return contenders_table(out)


@pytest.mark.crash
@pytest.mark.xdist_group("benchmark_kill")
def test_killed_worker_on_the_journal_file(kill_spec: Path, tmp_path: Path, kill_reference: pd.DataFrame) -> None:
    out = tmp_path / "journal"
    _check_killed_worker_study(kill_spec, out, None, ())
    pd.testing.assert_frame_equal(contenders_table(out), kill_reference)


@pytest.mark.crash
@pytest.mark.xdist_group("benchmark_kill")
def test_killed_worker_on_postgresql(tmp_path: Path, postgres_url: str, kill_reference: pd.DataFrame) -> None:
    # a study of its own (a unique name): the server's database is shared with other tests
    spec = write_spec(tmp_path, tiny_spec(budget=2500, name=f"tiny_{uuid.uuid4().hex[:8]}"))
    out = tmp_path / "postgres"
    extra = ("--storage", postgres_url, "--heartbeat-interval", "1", "--grace-period", "3")
    _check_killed_worker_study(spec, out, postgres_url, extra)
    assert not (out / "benchmark.log").exists()  # the study is on the server
    pd.testing.assert_frame_equal(contenders_table(out), kill_reference)


def _children(pid: int) -> list[int]:
    text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    return [int(child) for child in text.split()]


@pytest.mark.crash
def test_resume_after_the_launcher_is_killed_runs_only_the_missing_cells(tmp_path: Path) -> None:
    spec = write_spec(tmp_path, tiny_spec(budget=3000, checkpoint_freq=1000, seeds=[0, 1]))
    out = tmp_path / "out"
    process = launcher(spec, out, "--n-workers", "2")
    study = study_of(spec, out)
    deadline = time.monotonic() + 120
    checkpoint = None
    while checkpoint is None and time.monotonic() < deadline:  # a cell is past a checkpoint and not finished
        for path in out.glob("cells/*/*/*/train/*/*/checkpoints/step_*"):
            if not list(path.parent.parent.glob("*.zip")):
                checkpoint = path
        time.sleep(0.05)
    assert checkpoint is not None
    workers = _children(process.pid)
    process.kill()
    process.communicate()
    for worker in workers:  # the workers die with their launcher
        for _ in range(100):
            if not Path(f"/proc/{worker}").exists() or "Z" in Path(f"/proc/{worker}/stat").read_text().split()[2]:
                break
            time.sleep(0.05)
        else:
            raise AssertionError(f"worker {worker} outlived its launcher")
    done_before = {cell: trial.number for cell, trial in completed(study).items()}
    assert len(done_before) < 4
    again = launcher(spec, out)
    output = again.communicate(timeout=60)[0]
    assert again.returncode == 2 and "--resume finishes the missing ones" in output
    resumed = launcher(spec, out, "--resume")
    output = resumed.communicate(timeout=180)[0]
    assert resumed.returncode == 0, output
    after = completed(study)
    assert set(after) == {c.id for c in load_spec(spec).cells()}
    assert all(after[cell].number == number for cell, number in done_before.items())  # not trained again
    infos = [trial.user_attrs[INFO_ATTR] for trial in after.values()]
    step = int(checkpoint.name.removeprefix("step_"))
    assert any(info["resumed_from"] is not None and info["resumed_from"] >= step for info in infos), infos
    # return against compute: a resumed cell's seconds are only its last part, so it has no row
    compute = pd.read_csv(out / "report" / "Pendulum-v1" / "main" / "benchmark_compute.csv")
    whole = {
        (cell.split(":")[0], int(cell.split(":")[-1]))
        for cell, trial in after.items()
        if trial.user_attrs[INFO_ATTR]["resumed_from"] is None and trial.user_attrs[INFO_ATTR]["trained"]
    }
    assert set(zip(compute["model"], compute["seed"], strict=True)) == whole and len(whole) < 4


# --- the studies of benchmarks/specs -------------------------------------------------------------------------------

SPECS = sorted((Path(__file__).parent.parent / "benchmarks" / "specs").glob("*.yml"))


def _contender_key(contender: dict[str, Any]) -> str:
    """What a contender's smoke run exercises: its algo, recipe, the keys its hyperparameters override, wrappers."""
    return yaml.safe_dump([contender.get("algo"), contender.get("recipe"), sorted(contender.get("hyperparams", {}))])


def _smoke_contenders() -> dict[str, set[str]]:
    """
    Per spec of benchmarks/specs, the contenders its smoke run trains: each distinct trained contender
    (:func:`_contender_key`, its wrappers included) once across the specs in their order, the contenders a reference
    names, and at least one per spec; every fixed policy runs (they cost nothing).
    """
    seen: set[str] = set()
    kept: dict[str, set[str]] = {}
    for path in SPECS:
        spec = yaml.safe_load(path.read_text())
        references = {spec.get("reference")} | {e.get("reference") for e in (spec.get("evaluations") or {}).values()}
        trained = [c for c in spec["contenders"] if "policy" not in c]
        names = set()
        for contender in trained:
            key = _contender_key(contender) + yaml.safe_dump(contender.get("wrappers"))
            if key not in seen or contender["name"] in references:
                names.add(contender["name"])
            seen.add(key)
        kept[path.stem] = names or {trained[0]["name"]}
    return kept


def shrunk(path: Path, budget: int = 200) -> dict[str, Any]:
    """
    A spec of benchmarks/specs at a smoke-test scale: one seed, ``budget`` steps, one episode per cell, and of its
    trained contenders those that no earlier spec's smoke run covers (:func:`_smoke_contenders`).
    """
    spec = yaml.safe_load(path.read_text())
    kept = _smoke_contenders()[path.stem]
    spec["contenders"] = [c for c in spec["contenders"] if "policy" in c or c["name"] in kept]
    spec.update(seeds=[0], budget=budget, checkpoint_freq=0)
    for env in spec["envs"]:
        if isinstance(env, dict):
            env.pop("budget", None)
    if spec.get("training"):
        spec["training"] = {"eval_freq": budget // 2, "eval_episodes": 1}
    evaluations = spec.get("evaluations") or {"main": spec.pop("evaluation", None) or {}}
    spec.pop("evaluation", None)
    for evaluation in evaluations.values():
        evaluation["episodes"] = 1
        for part in ("attacks", "search"):
            if isinstance(evaluation.get(part), dict):
                evaluation[part]["episodes"] = 1
        if isinstance(evaluation.get("search"), dict):
            evaluation["search"]["trials"] = 2
        if "attacks" in evaluation:
            evaluation["attacks"]["eps"] = evaluation["attacks"]["eps"][:1]
    spec["evaluations"] = evaluations
    for contender in spec["contenders"]:
        if contender.get("algo") not in (None, "cvar_reinforce", "cvar_ac"):  # an off-policy warm-up the budget passes
            contender["hyperparams"] = {**contender.get("hyperparams", {}), "learning_starts": budget // 2}
    return spec


@pytest.mark.parametrize("path", SPECS, ids=[path.stem for path in SPECS])
def test_every_study_spec_reads(path: Path) -> None:
    spec = load_spec(path)
    assert spec.name == path.stem
    assert "sb3-robust benchmark " + f"benchmarks/specs/{path.name}" in path.read_text()  # the command it prints
    assert all(set(spec.seeds).isdisjoint(e.seed_range) for e in spec.evaluations.values())


@pytest.mark.parametrize("path", SPECS, ids=[path.stem for path in SPECS])
def test_every_study_spec_runs_at_a_smoke_scale(path: Path, tmp_path: Path) -> None:
    spec = write_spec(tmp_path, shrunk(path))
    out = tmp_path / "out"
    assert run_cli(str(spec), "--out", str(out)) == 0
    study = study_of(spec, out)
    assert complete_counts(study) == {cell.id: 1 for cell in load_spec(spec).cells()}
    assert (out / "report" / "summary.md").is_file()


def test_policy_kwargs_and_a_reference_per_evaluation(tmp_path: Path) -> None:
    """The PR-MDP game's optimal actor (a fixed policy with its α) as the reference of the evaluation against the
    game's adversary, the LQR policy as the nominal one's."""
    lqr = {"name": "lqr", "policy": "sb3_robust.envs.double_integrator:optimal_predictor"}
    game = {"name": "game", "policy": "sb3_robust.envs.double_integrator:game_predictor", "policy_kwargs": {"alpha": 0.1}}
    plain = {"episodes": 6, "discount": 0.99}
    spec = tiny_spec(
        envs=[{"id": "DoubleIntegrator-v0", "env_kwargs": {"action_limit": 6.0}}],
        contenders=[lqr, game],
        reference="lqr",
        evaluation=None,
        evaluations={
            "nominal": plain,
            "game": {**plain, "env_kwargs": {"adversary": "probabilistic", "adversary_alpha": 0.1}, "reference": "game"},
        },
    )
    path = write_spec(tmp_path, spec)
    out = tmp_path / "out"
    assert run_cli(str(path), "--out", str(out)) == 0
    report = out / "report" / "DoubleIntegrator-v0"
    nominal = pd.read_csv(report / "nominal" / "benchmark_reference.csv").set_index("model")
    against = pd.read_csv(report / "game" / "benchmark_reference.csv").set_index("model")
    assert nominal.loc["lqr", "iqm"] == pytest.approx(1.0) and nominal.loc["game", "iqm"] > 1.0  # LQR is the optimum
    assert against.loc["game", "iqm"] == pytest.approx(1.0) and against.loc["lqr", "iqm"] > 1.0  # the game's optimum
    assert "nominal / game's" in (out / "report" / "summary.md").read_text()
    # another α is another cell: the factory's keyword arguments are part of what the cell is
    changed = {**spec, "contenders": [lqr, {**game, "policy_kwargs": {"alpha": 0.2}}]}
    cells = {c.contender.name: c for c in parse_spec(changed).cells()}
    first = {c.contender.name: c for c in parse_spec(spec).cells()}
    assert training_key(cells["game"], parse_spec(changed)) != training_key(first["game"], parse_spec(spec))
    assert training_key(cells["lqr"], parse_spec(changed)) == training_key(first["lqr"], parse_spec(spec))


def test_a_contenders_wrappers_go_after_its_recipes() -> None:
    """A recipe's own env_wrapper (the world's reward scale) stays, the contender's randomisation wraps after it."""
    from sb3_robust.benchmark.cells import hyperparameters

    randomise = {"sb3_robust.wrappers.ParameterRandomizationWrapper": {"scale_ranges": {"wall_prob": [0.5, 4.0]}}}
    contenders = [
        {"name": "dqn", "algo": "dqn", "recipe": "ince_world_dqn"},
        {"name": "dqn_dr", "algo": "dqn", "recipe": "ince_world_dqn", "wrappers": [randomise]},
    ]
    spec = parse_spec(tiny_spec(envs=["sb3_robust/RandomBarrier-v0"], contenders=contenders, evaluation={"episodes": 1}))
    plain, randomised = (hyperparameters(cell) for cell in spec.cells()[:: len(spec.seeds)])
    scale = {"sb3_robust.wrappers.ScaleReward": {"scale": 0.01}}
    assert plain["env_wrapper"] == [scale] and randomised["env_wrapper"] == [scale, randomise]
