"""The demo (``make demo``): its own code path, reproducible to the last digit; its command line; its report folder."""

import random
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import torch as th

from sb3_robust import demo, evaluation, recipes

#: The report's tables (the summary holds the date and the command line, the PNG is a picture of these)
TABLES = ("episodes", "per_cell", "per_member", "contenders", "comparison")


def _disturb_global_streams() -> None:
    """Advance python's, numpy's and torch's global generators, as anything run before the demo would."""
    random.random()
    np.random.rand(7)
    th.rand(11)


def _weights(model: Any) -> dict[str, bytes]:
    return {key: value.numpy().tobytes() for key, value in model.policy.state_dict().items()}


def test_two_runs_print_the_same_tables(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """run_demo, the function main calls, twice at a small budget: the same printed tables and report tables, byte
    for byte (sampled actions in the evaluation, so the policies' weights matter, not only their greedy routes)."""
    threads = th.get_num_threads()
    try:
        results = []
        for run in range(2):
            _disturb_global_streams()
            results.append(demo.run_demo(tmp_path / f"run{run}", timesteps=500, episodes=25, progress_bar=False))
    finally:
        th.set_num_threads(threads)
    first, second = results
    for name, model in first["models"].items():
        assert _weights(model) == _weights(second["models"][name]), name
    assert first["text"] == second["text"]
    assert first["text"] in capsys.readouterr().out
    for table in TABLES:
        assert first["paths"][table].read_bytes() == second["paths"][table].read_bytes(), table
    # the tables say something: 2 methods x 6 wall probabilities x 25 episodes, the crashes among them
    episodes = pd.read_csv(first["paths"]["episodes"])
    assert len(episodes) == 2 * len(recipes.DEMO_WALL_FACTORS) * 25
    assert set(episodes["return"]) <= {470.0, -65.0, 415.0} and (episodes["return"] == -65.0).any()
    assert list(first["cells"]["model"].unique()) == ["REINFORCE", "VaR-PG"]


def test_another_seed_trains_other_policies(tmp_path: Path) -> None:
    """The weights' comparison above can fail: the training seed reaches them. (At this budget two seeds' policies
    are still so alike that their sampled routes, hence the tables, can coincide: the weights are the sharp check.)"""
    runs = [
        demo.run_demo(tmp_path / f"seed{seed}", timesteps=300, seed=seed, episodes=10, methods=["var"], progress_bar=False)
        for seed in (0, 1)
    ]
    assert _weights(runs[0]["models"]["VaR-PG"]) != _weights(runs[1]["models"]["VaR-PG"])


@pytest.mark.slow
def test_the_constraint_takes_the_detour(tmp_path: Path) -> None:
    """The demo's figures at its own budget: REINFORCE goes straight and crashes as often as the wall comes; VaR-PG
    takes the detour and keeps P(return < 300) under its 1 % at the trained 3 %."""
    result = demo.run_demo(tmp_path, timesteps=recipes.DEMO_TIMESTEPS, episodes=1_000, progress_bar=False)
    cells = result["cells"].set_index(["model", "wall_prob"])
    risk = cells["P(return < 300)"]
    assert 0.02 < risk["REINFORCE", 0.03] < 0.04 and risk["VaR-PG", 0.03] <= 0.01
    assert cells.loc[("REINFORCE", 0.03), "mean"] > cells.loc[("VaR-PG", 0.03), "mean"]
    assert cells.loc[("REINFORCE", 0.3), "mean"] < cells.loc[("VaR-PG", 0.3), "mean"]


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--threads", "0"], "--threads"),
        (["--timesteps", "-5"], "--timesteps"),
        (["--episodes", "0"], "--episodes"),
        (["--seed", "-1"], "--seed"),
        (["--methods", "ddpg"], "--methods"),
        (["--out", "{file}/out"], "--out"),
    ],
)
def test_command_line(
    argv: list[str], flag: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The demo's arguments are checked before it trains anything (``--out`` included)."""
    monkeypatch.setattr(recipes, "make_route_choice_model", lambda *args, **kwargs: pytest.fail("training started"))
    (tmp_path / "file").write_text("")
    argv = [arg.format(file=tmp_path / "file") for arg in argv]
    with pytest.raises(SystemExit) as error:
        demo.main(argv)
    assert error.value.code == 2
    assert flag in capsys.readouterr().err


def test_an_earlier_report_is_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A second demo run writes beside the first report (saying where) instead of replacing it; --overwrite does."""

    class Model:
        def learn(self, *args: Any, **kwargs: Any) -> None:
            pass

    table = pd.DataFrame(
        {
            "model": ["REINFORCE", "REINFORCE", "VaR-PG", "VaR-PG"],
            "member": 0,
            "wall_prob": [1.0, 10.0, 1.0, 10.0],
            "noise_mode": "pr",
            "noise_prob": 0.0,
            "attack": "none",
            "eps": 0.0,
            "source": "grid",
            "trial": -1,
            "episode": 0,
            "seed": 0,
            "return": [470.0, -65.0, 415.0, 415.0],
            "episode_length": 1,
        }
    )
    monkeypatch.setattr(recipes, "make_route_choice_model", lambda *args, **kwargs: Model())
    monkeypatch.setattr(evaluation, "evaluate_robustness", lambda *args, **kwargs: table)
    out = tmp_path / "demo_output"
    argv = ["--out", str(out), "--timesteps", "1", "--episodes", "1", "--no-progress-bar"]
    demo.main(argv)
    first = sorted(p.name for p in out.iterdir())
    demo.main(argv)
    assert f"this one goes to {out}_2" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == first
    assert sorted(p.name for p in (tmp_path / "demo_output_2").iterdir()) == first
    demo.main([*argv, "--overwrite"])
    assert not (tmp_path / "demo_output_3").exists()
