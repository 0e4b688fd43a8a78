"""Tests of ``sb3-robust robustness`` (sb3_robust/zoo/robustness.py): every flag, and a clear error for bad values."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from helpers import explain, run_cli
from stable_baselines3 import PPO, TD3

from sb3_robust import ActionRobustDDPG
from sb3_robust.zoo import cli

ROBUST_ENV = "InvertedPendulum-v5"
TINY = {"policy_kwargs": {"net_arch": [16]}, "buffer_size": 1000, "seed": 0}


@pytest.fixture(scope="module")
def robustness_models(tmp_path_factory):
    """A tiny ActionRobustDDPG zip, two stock TD3 zips (a group of seeds), a PPO zip and a fake zoo run folder."""
    root = tmp_path_factory.mktemp("robustness")
    with pytest.MonkeyPatch.context() as monkeypatch:
        monkeypatch.chdir(root)
        ar_ddpg = ActionRobustDDPG("MlpPolicy", ROBUST_ENV, learning_starts=50, **TINY).learn(150)
        ar_ddpg.save(root / "ar_ddpg.zip")
        for seed in (0, 1):
            (root / f"td3_seed{seed}").mkdir()
            TD3("MlpPolicy", ROBUST_ENV, **{**TINY, "seed": seed}).save(root / f"td3_seed{seed}" / "best_model.zip")
        PPO("MlpPolicy", ROBUST_ENV, n_steps=64, policy_kwargs={"net_arch": [8]}).save(root / "ppo.zip")
    run_dir = root / "logs" / "ar_ddpg" / f"{ROBUST_ENV}_1"
    run_dir.mkdir(parents=True)
    ar_ddpg.save(run_dir / f"{ROBUST_ENV}.zip")
    return root, run_dir


@pytest.mark.xdist_group("robustness_models")
def test_cli_robustness_end_to_end(robustness_models):
    """Two zips, a zoo run folder and a glob group, a 2-axis grid with noise, attacks and a search, in one run."""
    root, run_dir = robustness_models
    args = [
        "robustness",
        "--env",
        ROBUST_ENV,
        "--model",
        f"ar:ar_ddpg={root / 'ar_ddpg.zip'}",
        "--model",
        f"zoo:ar_ddpg={run_dir}",
        "--model",
        f"td3={root / 'td3_seed*'}",
        "--param",
        "body_mass=0.5:2:3",
        "--param",
        "dof_damping[hinge]=1,2",
        "--noise",
        "0,0.5",
        "--noise-mode",
        "nr",
        "--obs-attack",
        "random,fgsm",
        "--eps",
        "0.01",
        "0.05",
        "--worst-case",
        "search",
        "--search-trials",
        "2",
        "--search-episodes",
        "1",
        "--episodes",
        "1",
        "--noise-episodes",
        "1",
        "--attack-episodes",
        "1",
        "--seed",
        "3",
        "--out",
        "out",
    ]
    result = run_cli(args, root)
    assert result.returncode == 0, explain(result)
    out = root / "out"
    for name in (
        "episodes.csv",
        "per_cell.csv",
        "per_member.csv",
        "contenders.csv",
        "comparison.csv",
        "attacks.csv",
        "parameter_curves.png",
        "heatmap.png",
        "noise_heatmap.png",
        "attacks.png",
        "summary.md",
        "summary.json",
    ):
        assert (out / f"robustness_{name}").is_file(), name
    episodes = pd.read_csv(out / "robustness_episodes.csv")
    assert list(episodes["model"].unique()) == ["ar", "zoo", "td3"]
    assert episodes.groupby("model")["member"].nunique().to_dict() == {"ar": 1, "zoo": 1, "td3": 2}
    grid = episodes[episodes["source"] == "grid"]
    # 4 runs x 3 masses x 2 dampings x 2 noise levels x 1 episode
    assert len(grid) == 4 * 3 * 2 * 2
    assert sorted(grid["body_mass"].unique()) == [0.5, 1.25, 2.0]
    assert set(episodes["noise_mode"]) == {"nr"}
    # 4 runs x (2 attacks x 2 budgets + the unattacked reference) x 1 episode
    assert len(episodes[episodes["source"] == "attack"]) == 4 * (2 * 2 + 1)
    assert (episodes[episodes["source"] == "search_trial"].groupby(["model", "member"])["trial"].nunique() == 2).all()
    assert episodes["seed"].min() == 3
    # the run folder holds the same model as ar_ddpg.zip, and every model sees the same seeds: same returns
    by_model = {name: group["return"].to_numpy() for name, group in grid.groupby("model")}
    assert list(by_model["zoo"]) == list(by_model["ar"])
    summary = json.loads((out / "robustness_summary.json").read_text())
    assert summary["settings"]["seed"] == 3 and summary["models"] == {"ar": 1, "zoo": 1, "td3": 2}
    assert len(summary["metadata"]["model_files"]["td3"]) == 2


def test_cli_robustness_classic_control(tmp_path):
    """The issue's second example, on CartPole's pole mass and length."""
    from stable_baselines3 import DQN

    DQN("MlpPolicy", "CartPole-v1", policy_kwargs={"net_arch": [8]}).save(tmp_path / "dqn.zip")
    args = ["--env", "CartPole-v1", "--model", f"dqn={tmp_path / 'dqn.zip'}", "--param", "masspole=0.5:3:3"]
    cli.robustness([*args, "--param", "length=0.5:2:2", "--episodes", "1", "--out", str(tmp_path / "out")])
    episodes = pd.read_csv(tmp_path / "out" / "robustness_episodes.csv")
    assert sorted(episodes["masspole"].unique()) == [0.5, 1.75, 3.0] and sorted(episodes["length"].unique()) == [0.5, 2.0]


def _no_model_loading(monkeypatch):
    """Make any model load fail the test: the checks under test must come first."""

    def load(cls, *args, **kwargs):
        pytest.fail(f"{cls.__name__}.load() was called before the arguments were checked")

    monkeypatch.setattr(ActionRobustDDPG, "load", classmethod(load))


def _robustness_error(args: list[str], capsys) -> str:
    """Run ``robustness`` in-process; it must exit with a parser error: return that one error line."""
    with pytest.raises(SystemExit) as error:
        cli.robustness(args)
    assert error.value.code == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert last.startswith("sb3-robust robustness: error: "), err
    assert "Traceback" not in err
    return last


@pytest.fixture
def dummy_model(tmp_path) -> str:
    """A --model whose file exists (nothing loads it: the tests check that arguments fail first)."""
    (tmp_path / "model.zip").write_bytes(b"")
    return f"ar_ddpg={tmp_path / 'model.zip'}"


def _args(model: str, tmp_path, *extra: str) -> list[str]:
    return ["--env", ROBUST_ENV, "--model", model, "--param", "body_mass=0.5:2:3", *extra, "--out", str(tmp_path / "out")]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--param", "body_mass"], "--param must be AXIS=VALUES"),
        (["--param", "body_mass=1:2"], "LOW:HIGH:N"),
        (["--param", "body_mass=0:2:3"], "must be in [0.001, 1000], got 0.0"),
        (["--param", "body_mass=1:2:1"], "LOW == HIGH"),
        (["--param", "body_mass=1,1"], "duplicates"),
        (["--param", "body_mass=2"], "names the axis 'body_mass' twice"),
        (["--param", "body mass=2"], "axis"),
        (["--param", "no_such_field=1,2"], "no_such_field"),
        (["--param", "body_mass[nobody]=1,2"], "nobody"),
        (["--noise", "0,1.5"], "--noise[1] must be in [0, 1]"),
        (["--noise", "x"], "--noise must be numbers"),
        (["--noise-mode", "xr"], "invalid choice"),
        (["--obs-attack", "nope", "--eps", "0.1"], "--obs-attack must be among"),
        (["--obs-attack", "pgd"], "--obs-attack needs budgets"),
        (["--eps", "0.1"], "--eps is given without --obs-attack"),
        (["--obs-attack", "pgd", "--eps", "0"], "--eps[0] must be in [1e-06, 1000]"),
        (["--obs-attack", "pgd", "--eps", "1e30"], "--eps[0] must be in [1e-06, 1000], got 1e+30"),
        (["--obs-attack", "pgd", "--eps", "0.1", "--attack-steps", "100000"], "--attack-steps must be in [1, 10000]"),
        (["--param", "body_mass=1e-300,1"], "must be in [0.001, 1000]"),
        (["--obs-attack", "pgd", "--eps", "0.1,0.1"], "duplicates"),
        (["--attack-scale", "pixels"], "invalid choice"),
        (["--attack-steps", "0"], "--attack-steps must be in [1, "),
        (["--episodes", "0"], "--episodes must be in [1, "),
        (["--noise-episodes", "0"], "--noise-episodes must be in [1, "),
        (["--attack-episodes", "0"], "--attack-episodes must be in [1, "),
        (["--worst-case", "vertices"], "invalid choice"),
        (["--search-trials", "0"], "--search-trials must be in [1, "),
        (["--search-episodes", "0"], "--search-episodes must be in [1, "),
        (["--search-sampler", "grid"], "invalid choice"),
        (["--n-jobs", "0"], "--n-jobs must be in [1, "),
        (["--seed", "-1"], "--seed"),
        (["--env-kwargs", "max_episode_steps"], "--env-kwargs"),
    ],
)
def test_cli_robustness_bad_values(tmp_path, capsys, monkeypatch, dummy_model, extra, message):
    _no_model_loading(monkeypatch)
    if extra[:2] == ["--param", "body_mass=2"]:
        args = _args(dummy_model, tmp_path, *extra)
    elif extra[0] == "--param":
        args = ["--env", ROBUST_ENV, "--model", dummy_model, *extra, "--out", str(tmp_path / "out")]
    else:
        args = _args(dummy_model, tmp_path, *extra)
    assert message in _robustness_error(args, capsys)
    assert not (tmp_path / "out").exists()


def test_cli_robustness_search_needs_a_box(tmp_path, capsys, monkeypatch, dummy_model):
    _no_model_loading(monkeypatch)
    args = ["--env", ROBUST_ENV, "--model", dummy_model, "--param", "body_mass=1", "--worst-case", "search"]
    assert "--worst-case search needs a --param axis" in _robustness_error(args, capsys)


@pytest.mark.xdist_group("robustness_models")
def test_cli_robustness_attack_the_model_cannot_take(robustness_models, tmp_path, capsys):
    root, _ = robustness_models
    args = ["--env", ROBUST_ENV, "--model", f"ppo={root / 'ppo.zip'}", "--obs-attack", "fgsm", "--eps", "0.1"]
    line = _robustness_error([*args, "--episodes", "1", "--out", str(tmp_path / "out")], capsys)
    assert "--obs-attack: 'fgsm' cannot attack model 'ppo'" in line


@pytest.mark.xdist_group("robustness_models")
@pytest.mark.parametrize(
    "specs, message",
    [
        (("no_equal_sign.zip",), "--model must be [NAME:]ALGO=PATH"),
        (("not_an_algo=model.zip",), "unknown algorithm 'not_an_algo'"),
        (("a:ar_ddpg={zip}", "a:ar_ddpg={zip}"), "two models are named 'a'"),
        (("ar_ddpg={root}/nothing_*",), "matches no file or folder"),
        (("ar_ddpg={root}/missing.zip",), "model file not found"),
        (("ar_ddpg={root}",), "no InvertedPendulum-v5.zip or best_model.zip"),
    ],
    ids=["no-equal-sign", "unknown-algo", "duplicate-name", "empty-glob", "missing-file", "folder-without-model"],
)
def test_cli_robustness_bad_model(robustness_models, tmp_path, capsys, specs, message):
    root, _ = robustness_models
    args = ["--env", ROBUST_ENV]
    for spec in specs:
        args += ["--model", spec.format(zip=root / "ar_ddpg.zip", root=root)]
    assert message in _robustness_error([*args, "--out", str(tmp_path / "out")], capsys)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("where", ["file", "under-file"])
def test_cli_robustness_out_is_checked_first(tmp_path, capsys, monkeypatch, dummy_model, where):
    _no_model_loading(monkeypatch)
    (tmp_path / "a_file").write_text("")
    out = tmp_path / "a_file" if where == "file" else tmp_path / "a_file" / "sub"
    line = _robustness_error(["--env", ROBUST_ENV, "--model", dummy_model, "--out", str(out)], capsys)
    assert "--out" in line and "a_file" in line


def test_cli_robustness_unknown_env(tmp_path, capsys, monkeypatch, dummy_model):
    _no_model_loading(monkeypatch)
    line = _robustness_error(["--env", "NoSuchEnv-v0", "--model", dummy_model, "--out", str(tmp_path / "out")], capsys)
    assert "NoSuchEnv-v0" in line


def test_cli_robustness_help_shows_defaults(capsys):
    with pytest.raises(SystemExit) as error:
        cli.robustness(["--help"])
    assert error.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert out.startswith("usage: sb3-robust robustness")
    for flag in ("--param", "--noise-mode", "--obs-attack", "--eps", "--worst-case", "--search-trials", "--n-jobs"):
        assert flag in out
    for default in ("(default: 100)", "(default: 10)", "(default: robustness)", "(default: grid)", "(default: 1)"):
        assert default in out
    assert "(default: None)" not in out


# ---------------------------------------------------------------------------------------------------------- no data loss
def test_cli_robustness_never_replaces_a_report(tmp_path, capsys):
    """Two runs with the same --out: the second writes beside the first and says where; --overwrite replaces."""
    from stable_baselines3 import DQN

    DQN("MlpPolicy", "CartPole-v1", policy_kwargs={"net_arch": [8]}).save(tmp_path / "dqn.zip")
    out = tmp_path / "robustness"
    args = ["--env", "CartPole-v1", "--model", f"dqn={tmp_path / 'dqn.zip'}", "--episodes", "1", "--out", str(out)]
    cli.robustness(args)
    assert f"report written to {out}" in capsys.readouterr().out
    first = {path.name: path.read_bytes() for path in out.iterdir()}
    cli.robustness([*args, "--seed", "5"])
    stdout = capsys.readouterr().out
    second = tmp_path / "robustness_2"
    assert f"--out {out} already holds a report: this one goes to {second}" in stdout
    assert f"report written to {second}" in stdout
    assert {path.name: path.read_bytes() for path in out.iterdir()} == first  # the earlier report is untouched
    assert json.loads((second / "robustness_summary.json").read_text())["settings"]["seed"] == 5
    cli.robustness([*args, "--seed", "6", "--overwrite"])
    assert f"report written to {out}" in capsys.readouterr().out
    assert json.loads((out / "robustness_summary.json").read_text())["settings"]["seed"] == 6
    assert not (tmp_path / "robustness_3").exists()


@pytest.mark.xdist_group("robustness_models")
def test_cli_robustness_attack_reference_is_on_the_attack_episodes(robustness_models, tmp_path):
    """--episodes 3, --attack-episodes 2: the ε = 0 reference is the 2 attacked seeds unattacked, not the grid's 3."""
    root, _ = robustness_models
    args = ["--env", ROBUST_ENV, "--model", f"td3={root / 'td3_seed0' / 'best_model.zip'}", "--obs-attack", "random"]
    cli.robustness([*args, "--eps", "0.01", "--episodes", "3", "--attack-episodes", "2", "--out", str(tmp_path / "out")])
    episodes = pd.read_csv(tmp_path / "out" / "robustness_episodes.csv")
    attacks = episodes[episodes["source"] == "attack"]
    reference, attacked = attacks[attacks["attack"] == "none"], attacks[attacks["attack"] == "uniform"]
    assert reference["seed"].tolist() == attacked["seed"].tolist() == [0, 1]
    table = pd.read_csv(tmp_path / "out" / "robustness_attacks.csv")
    none = table[table["attack"] == "none"].iloc[0]
    assert none["eps"] == 0.0 and none["n_episodes"] == 2
    assert none["mean_return"] == pytest.approx(reference["return"].mean())


# ---------------------------------------------------------------------------------------------------------- model files
@pytest.fixture(scope="module")
def model_files(tmp_path_factory):
    """A tiny TD3 zip and a tiny GamidTD3 zip (net_arch [8], 0 steps: constructed and saved), and damaged files."""
    import zipfile

    from sb3_robust import GamidTD3

    root = tmp_path_factory.mktemp("model_files")
    TD3("MlpPolicy", ROBUST_ENV, policy_kwargs={"net_arch": [8]}, buffer_size=100).save(root / "td3.zip")
    GamidTD3("MlpPolicy", ROBUST_ENV, policy_kwargs={"net_arch": [8]}, buffer_size=100).save(root / "gamid_td3.zip")
    content = (root / "td3.zip").read_bytes()
    (root / "truncated.zip").write_bytes(content[: len(content) // 2])
    (root / "empty.zip").write_bytes(b"")
    (root / "not_a_zip.zip").write_text("not a model\n")
    with zipfile.ZipFile(root / "td3.zip") as source, zipfile.ZipFile(root / "bad_json.zip", "w") as target:
        for entry in source.namelist():
            target.writestr(entry, b"{not json" if entry == "data" else source.read(entry))
    return root


@pytest.mark.parametrize(
    ("spec", "file", "words"),
    [
        ("td3", "truncated.zip", ()),
        ("td3", "empty.zip", ("empty",)),
        ("td3", "not_a_zip.zip", ("zip",)),
        ("td3", "bad_json.zip", ("JSON",)),
        ("ar_ddpg", "td3.zip", ("ActionRobustDDPG",)),
        ("td3", "gamid_td3.zip", ("GamidTD3", "TD3")),  # scored as TD3 before: the ensemble is not a TD3
    ],
    ids=["truncated", "empty", "not-a-zip", "bad-json", "td3-as-ar_ddpg", "gamid_td3-as-td3"],
)
def test_cli_robustness_refuses_a_wrong_model_file(model_files, tmp_path, capsys, monkeypatch, spec, file, words):
    """Each is one line naming the file and what is wrong, exit status 2, before any model loads or episode runs."""
    import rl_zoo3.utils

    import sb3_robust.evaluation

    def fail(*args, **kwargs):
        pytest.fail("the evaluation started before the model files were checked")

    monkeypatch.setattr(sb3_robust.evaluation, "evaluate_robustness", fail)
    from sb3_robust.zoo import register_zoo

    register_zoo()
    monkeypatch.setattr(rl_zoo3.utils.ALGOS[spec], "load", classmethod(fail))
    path = model_files / file
    args = ["--env", ROBUST_ENV, "--model", f"{spec}={path}", "--episodes", "1", "--out", str(tmp_path / "out")]
    line = _robustness_error(args, capsys)
    assert str(path) in line and "--model" in line, line
    for word in words:
        assert word in line, line
