"""Every ```python block of README.md and docs/**/*.md runs as printed, at a tiny training budget.

The blocks of one file run in order in one namespace, as a reader runs a page top to bottom, in a temporary
working directory. Training budgets are cut to a few hundred steps (``learn(N)`` / ``total_timesteps=N`` /
``"--n-timesteps", "N"`` → 120), evaluation episodes to at most two per cell (``n_episodes=N`` and its siblings) and
worker processes to one; nothing else of a snippet is changed. A page that uses MuJoCo (or the Fetch tasks) is
skipped when ``mujoco`` (``gymnasium_robotics``) is not installed.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pytest
import torch as th

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
# A fenced python block: ```python ... ``` (MyST's ```{code-block} python is not used by the pages).
FENCE = re.compile(r"^```python[^\n]*\n(.*?)^```", re.MULTILINE | re.DOTALL)
BUDGET = 120  # just past SB3's default learning_starts (100): a few real gradient steps
EPISODES = 2  # evaluation episodes per cell: enough to exercise the averaging
SUBSTITUTIONS = (
    # model.learn(100_000, ...) / learn(total_timesteps=1_000_000, ...)
    (re.compile(r"\.learn\(\s*(total_timesteps\s*=\s*)?[\d_]+(?:\.\d+)?(?:e\d+)?"), rf".learn(\g<1>{BUDGET}"),
    (re.compile(r"\bn_jobs\s*=\s*\d+"), "n_jobs=1"),
    # checkpoints every N steps: within the cut budget
    (re.compile(r"\bsave_freq\s*=\s*[\d_]+"), "save_freq=100"),
    # the zoo's command line: sys.argv = [..., "--n-timesteps", "20000", ...]
    (re.compile(r"([\"'](?:--n-timesteps|-n)[\"'],\s*)[\"'][\d_]+[\"']"), rf'\g<1>"{BUDGET}"'),
    # evaluation episodes per cell: n_episodes=100 / noise_n_episodes=10 / attack_n_episodes / search_episodes
    (
        re.compile(r"\b((?:noise_|attack_)?n_episodes|search_episodes)\s*=\s*([\d_]+)"),
        lambda match: f"{match.group(1)}={min(int(match.group(2)), EPISODES)}",
    ),
)
MUJOCO = re.compile(r"-v5\b|-v4\b|mujoco|MuJoCo|MassWrapper|MassShiftWrapper|body_mass")
FETCH = re.compile(r"Fetch\w*-v4")


def doc_files() -> list[Path]:
    """README.md and every docs page, without the build and the generated tables."""
    pages = sorted(path for path in DOCS.rglob("*.md") if not {"_build", "results"} & set(path.relative_to(DOCS).parts))
    return [ROOT / "README.md", *pages]


def snippets(path: Path) -> list[str]:
    """The python blocks of one file, in order."""
    return [match.group(1) for match in FENCE.finditer(path.read_text())]


def shrink(code: str) -> str:
    """The snippet at the test's budget."""
    for pattern, replacement in SUBSTITUTIONS:
        code = pattern.sub(replacement, code)
    return code


FILES = [path for path in doc_files() if snippets(path)]


def test_the_pages_have_snippets() -> None:
    """The collection finds the README's examples (a broken pattern would make every test below vacuous)."""
    assert len(snippets(ROOT / "README.md")) >= 6
    assert shrink("model.learn(1_000_000, progress_bar=True)") == f"model.learn({BUDGET}, progress_bar=True)"
    assert shrink("m.learn(total_timesteps=2e5)") == f"m.learn(total_timesteps={BUDGET})"
    assert shrink('["--algo", "td3", "--n-timesteps", "20_000"]') == f'["--algo", "td3", "--n-timesteps", "{BUDGET}"]'
    assert shrink("f(n_episodes=100, noise_n_episodes=1)") == f"f(n_episodes={EPISODES}, noise_n_episodes=1)"


@pytest.mark.parametrize("path", FILES, ids=[path.relative_to(ROOT).as_posix() for path in FILES])
def test_snippets_run(path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Run the file's python blocks in order in one namespace; any exception fails with the block's number."""
    codes = snippets(path)
    text = "\n".join(codes)
    if MUJOCO.search(text):
        pytest.importorskip("mujoco")
    if FETCH.search(text):
        pytest.importorskip("gymnasium_robotics")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    threads = th.get_num_threads()
    th.set_num_threads(1)
    namespace: dict[str, object] = {"__name__": "__main__"}
    try:
        for index, code in enumerate(codes, start=1):
            compiled = compile(shrink(code), f"{path.relative_to(ROOT)} (python block {index})", "exec")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # short budgets warn about warm-ups; the docs' point is the API
                exec(compiled, namespace)
    finally:
        th.set_num_threads(threads)
