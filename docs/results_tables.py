"""Write the docs' "Results" tables from the benchmark result files in ``benchmarks/results/``.

Every table is computed from a file that a benchmark script wrote (CSV, JSON, or its plain-text print), and each
carries the command that produced its data and the versions recorded beside it. ``docs/conf.py`` runs
:func:`write_all` at build time; ``python docs/results_tables.py`` does the same by hand. The output,
``docs/results/<page>.md``, is included by the algorithm pages and the evaluation page and is never edited by hand.
"""

from __future__ import annotations

import ast
import csv
import json
import re
import statistics
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
OUT = Path(__file__).resolve().parent / "results"

# Display names of the benchmark scripts' contender keys.
LABELS = {
    "ddpg": "DDPG",
    "td3": "TD3",
    "dqn": "DQN",
    "a2c": "A2C",
    "ar_ddpg": "AR-DDPG, PR-MDP (α = 0.1, N = 10)",
    "ar_ddpg_nr": "AR-DDPG, NR-MDP (α = 0.1, N = 1)",
    "ar_ddpg_pr_n10": "AR-DDPG, PR-MDP, N = 10",
    "ar_ddpg_nr_n1": "AR-DDPG, NR-MDP, N = 1",
    "ddpg_mass_rand": "DDPG, mass randomisation",
    "gamid_td3": "GamidTD3, K = 3",
    "gamid_td3_k1": "GamidTD3, K = 1",
    "gamid_td3_k3": "GamidTD3, K = 3",
    "gamid_td3_k5": "GamidTD3, K = 5",
    "gamid_td3_k7": "GamidTD3, K = 7",
    "aeap_n3": "AEAP, N = 3",
    "aeap_n7": "AEAP, N = 7",
    "aeap_conservative": "AEAP, conservative (N = 3)",
    "aeap_aggressive": "AEAP, aggressive (N = 7)",
    "reinforce": "REINFORCE (no constraint)",
    "cvar": "CVaRReinforce, CVaR constraint",
    "var": "CVaRReinforce, VaR constraint",
    "cvar_reinforce_lambda0": "CVaRReinforce, λ ≡ 0",
    "cvar_reinforce": "CVaRReinforce",
    "cvar_actor_critic": "CVaRActorCritic",
    "robust_dqn": "RobustDQN",
    "dqn_dr": "DQN + domain randomisation",
    "adversary_only": "adversary only",
    "barron_only": "Barron's loss only",
    "worst_fraction_only": "worst fraction only",
    "lqr": "LQR optimum",
    "pr_game": "PR-MDP game's optimum (α = 0.1)",
    "ar_ddpg_n1": "AR-DDPG, PR-MDP (α = 0.1, N = 1)",
    "nr_game": "NR-MDP game's optimum (α = 0.1)",
    "aeap": "AEAP",
}
METRICS = {
    "nominal_return": "nominal return",
    "cvar_return": "CVaR 10 % of the returns",
    "vertex_worst_return": "worst case (vertices)",
    "search_worst_return": "worst case (search)",
    "worst_case_return": "worst case (grid)",
    "overall_worst_return": "worst case (grid and search)",
    "normalized_auc": "normalised area",
    "nominal_std": "std of the returns",
    "success_rate": "success rate",
}
# The versions worth printing, in this order, where a report records them.
VERSION_KEYS = ("python", "stable-baselines3", "gymnasium", "mujoco", "torch", "numpy", "rl_zoo3", "optuna")


def label(key: str) -> str:
    """The display name of a contender key (the key itself when it has none)."""
    return LABELS.get(key, key)


def fmt(value: float, digits: int = 0) -> str:
    """A number with a thin space between thousands, as the pages print them."""
    text = f"{value:,.{digits}f}"
    return text.replace(",", "\u202f")


def md_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


#: The scripts ``sb3-robust benchmark`` specs replaced, and their specs: a table made by one of them says how to
#: run it (the commit that has it) and which spec runs its study today
REPLACED_SCRIPTS = {
    "robustness.py": "ar_ddpg_robustness.yml",
    "random_barrier.py": "random_barrier_world.yml and random_barrier_route_choice.yml",
    "robust_dqn.py": "robust_dqn_cartpole.yml and robust_dqn_barrier.yml",
    "ensembles.py": "ensembles_half_cheetah.yml and ensembles_fetch_reach.yml",
    "double_integrator.py": "double_integrator.yml",
}
#: The last commit with those scripts
SCRIPTS_COMMIT = "4862d21"


def _replaced(commands: Sequence[str]) -> list[str]:
    """``commands``, after a ``git checkout`` of the commit that has the script they run, if it was replaced."""
    for command in commands:
        match = re.match(r"python benchmarks/(\w+\.py)", command)
        if match and match.group(1) in REPLACED_SCRIPTS:
            script = match.group(1)
            note = f"# benchmarks/{script} made these numbers; benchmarks/specs/{REPLACED_SCRIPTS[script]} runs the study now"
            return [note, f"git checkout {SCRIPTS_COMMIT}", *commands]
    return list(commands)


def source_block(commands: Sequence[str], files: Sequence[Path], notes: Sequence[str] = ()) -> str:
    """The commands that produced a table, its files and the recorded versions/machine."""
    parts = ["```bash", *_replaced(commands), "```"]
    rel = ", ".join(f"`{path.relative_to(ROOT).as_posix()}`" for path in files)
    text = f"Data: {rel}."
    if notes:
        text += " Recorded: " + "; ".join(note.rstrip(" .;").removeprefix("Recorded: ") for note in notes) + "."
    parts.append(text)
    return "\n".join(parts)


def rel(path: Path) -> str:
    """A path relative to the repository, for the pages."""
    return path.relative_to(ROOT).as_posix()


# --------------------------------------------------------------------------------------------------------------
# Plain-text prints of the benchmark scripts
# --------------------------------------------------------------------------------------------------------------

_DATE = re.compile(r"\b\d{4}-\d{2}-\d{2}(T[\d:+.]+)?[:,;]?\s*")
_COMMAND = re.compile(r"(python benchmarks/\S+\.py.*?)(?:\s{3,}\(|$)")


@dataclass
class TextBlock:
    """One run in a text print: its comment header, commands, and the tables that follow."""

    comments: list[str] = field(default_factory=list)
    commands: list[str] = field(default_factory=list)
    lines: list[str] = field(default_factory=list)

    @property
    def record(self) -> list[str]:
        """The header's notes on versions and machine, without dates."""
        notes = []
        for comment in self.comments:
            if _COMMAND.search(comment) or comment.startswith(("recipe:", "Two runs", "Run ")):
                continue
            text = _DATE.sub("", comment).strip(" ()")
            if re.search(r"\d+\.\d+\.\d+|CPU|machine|threads", text):
                notes.append(text)
        return notes


def text_blocks(path: Path) -> list[TextBlock]:
    """Split a text print into runs: a run starts at a comment line naming a ``python benchmarks/`` command."""
    blocks: list[TextBlock] = []
    current: TextBlock | None = None
    for raw in path.read_text().splitlines():
        line = raw.rstrip()
        if line.startswith("#"):
            comment = line.lstrip("# ").strip()
            match = _COMMAND.search(comment)
            if current is None or (match and current.lines):
                current = TextBlock()
                blocks.append(current)
            current.comments.append(comment)
            if match:
                current.commands.append(match.group(1).strip())
        elif line:
            if current is None:
                current = TextBlock()
                blocks.append(current)
            current.lines.append(line)
    return blocks


def split_columns(line: str) -> list[str]:
    """The columns of a fixed-width text table (separated by two spaces or more)."""
    return [cell for cell in re.split(r"\s{2,}", line.strip()) if cell]


def text_tables(lines: Sequence[str]) -> list[tuple[list[str], list[list[str]]]]:
    """The fixed-width tables of a run: a header line, then rows of as many columns."""
    tables: list[tuple[list[str], list[list[str]]]] = []
    header: list[str] | None = None
    for line in lines:
        cells = split_columns(line)
        if len(cells) < 3 or "=" in line:
            header = None
            continue
        numeric = all(re.fullmatch(r"-?[\d.]+", cell) for cell in cells[1:])
        if not numeric:
            if cells[-1].startswith("(") and cells[-1].endswith(")"):  # a unit after the columns: "(µs)"
                cells = [f"{cells[0]} {cells[-1]}", *cells[1:-1]]
            header = cells
            tables.append((header, []))
        elif header is not None and len(cells) == len(header):
            tables[-1][1].append(cells)
    return tables


def throughput_section(path: Path, title: str, acting_title: str | None = None) -> str:
    """The throughput tables of ``benchmarks/throughput.py`` (or a script printing the same layout)."""
    parts = []
    for block in text_blocks(path):
        tables = text_tables(block.lines)
        if not tables:
            continue
        header, rows = tables[0]
        parts.append(md_table([header[0], *header[1:]], ([label(row[0]), *row[1:]] for row in rows)))
        if acting_title and len(tables) > 1:
            header, rows = tables[1]
            parts.append(acting_title)
            parts.append(md_table(["µs per action", *header[1:]], ([label(row[0]), *row[1:]] for row in rows)))
        setup = [line for line in block.lines if "=" in line and "algo=" in line]
        notes = block.record + [f"`{line}`" for line in setup]
        parts.append(source_block(block.commands, [path], notes))
    return f"### {title}\n\n" + "\n\n".join(parts)


_DI_ROW = re.compile(r"(\w+) seed (\d+): cost ([\d.]+) = ([\d.]+) x optimal \((\d+) s\)")


def double_integrator_runs(path: Path) -> list[tuple[TextBlock, dict[str, dict[int, float]]]]:
    """Each run of a ``benchmarks/double_integrator.py`` print: cost / optimal per algorithm and seed."""
    runs = []
    for block in text_blocks(path):
        ratios: dict[str, dict[int, float]] = defaultdict(dict)
        for line in block.lines:
            match = _DI_ROW.match(line)
            if match:
                ratios[match.group(1)][int(match.group(2))] = float(match.group(4))
        if ratios:
            runs.append((block, dict(ratios)))
    return runs


def double_integrator_section(algos: Sequence[str], files: Sequence[str], labels: dict[str, str] | None = None) -> str:
    """Cost / exact LQR optimum per seed, for ``algos``, from the double-integrator prints ``files``.

    :param algos: the algorithm keys to show
    :param files: the prints under ``benchmarks/results/``
    :param labels: row names by ``"<file>:<run index>:<algo>"`` or by algorithm key
    """
    labels = labels or {}
    rows, commands, paths, notes = [], [], [], []
    for name in files:
        path = RESULTS / name
        for index, (block, ratios) in enumerate(double_integrator_runs(path)):
            keep = [algo for algo in ratios if algo in algos]
            if not keep:
                continue
            paths.append(path)
            words = set(algos)
            commands += [c for c in block.commands if words & set(c.split()) and c not in commands]
            notes += [note for note in block.record if note not in notes]
            for algo in keep:
                values = [ratios[algo][seed] for seed in sorted(ratios[algo])]
                spread = f" ± {statistics.stdev(values):.3f}" if len(values) > 1 else ""
                row_label = labels.get(f"{name}:{index}:{algo}", labels.get(algo, label(algo)))
                seeds = ", ".join(str(seed) for seed in sorted(ratios[algo]))
                cells = ", ".join(f"{value:.3f}" for value in values)
                rows.append([row_label, seeds, cells, f"{statistics.fmean(values):.3f}{spread}"])
    table = md_table(["agent", "seeds", "cost / optimal, per seed", "mean ± std"], rows)
    files_ = list(dict.fromkeys(paths))
    return "### Double integrator: cost / exact LQR optimum\n\n" + table + "\n\n" + source_block(commands, files_, notes)


# --------------------------------------------------------------------------------------------------------------
# Evaluator reports (sb3_robust.evaluation.write_report: robustness_summary.json)
# --------------------------------------------------------------------------------------------------------------


def report(folder: Path) -> dict[str, Any]:
    """The summary JSON of an evaluator report folder."""
    with open(folder / "robustness_summary.json") as file:
        data: dict[str, Any] = json.load(file)
    return data


def versions_note(summary: dict[str, Any]) -> str:
    """The versions and source commit an evaluator report records."""
    versions = summary.get("versions", {})
    text = ", ".join(f"{key} {versions[key]}" for key in VERSION_KEYS if key in versions)
    source = summary.get("source") or {}
    commit = source.get("commit")
    if commit:
        text += f"; source commit {commit[:10]}" + (" (with uncommitted changes)" if source.get("dirty") else "")
    return text


def contenders_table(summary: dict[str, Any], metrics: Sequence[str], order: Sequence[str] | None = None) -> str:
    """Per contender and metric: median, IQM [95 % bootstrap CI] across the training seeds."""
    cells: dict[str, dict[str, str]] = defaultdict(dict)
    seeds: dict[str, int] = {}
    for row in summary["contenders"]:
        if row["metric"] in metrics:
            digits = 0 if max(abs(row["iqm"]), abs(row["median"])) >= 100 else 1
            cells[row["model"]][row["metric"]] = (
                f"{fmt(row['median'], digits)}, {fmt(row['iqm'], digits)} "
                f"[{fmt(row['iqm_ci_low'], digits)}, {fmt(row['iqm_ci_high'], digits)}]"
            )
            seeds[row["model"]] = int(row["n_members"])
    models = [model for model in (order or cells) if model in cells]
    header = ["variant", "seeds", *(METRICS.get(metric, metric) for metric in metrics)]
    return md_table(header, ([label(m), str(seeds[m]), *(cells[m].get(x, "") for x in metrics)] for m in models))


def report_setup(summary: dict[str, Any]) -> str:
    """The grid, episodes and search of an evaluator report, in one line."""
    settings = summary["settings"]
    axes = "; ".join(f"`{axis}` × {', '.join(f'{v:g}' for v in values)}" for axis, values in settings["params"].items())
    text = f"`{summary['env_id']}`, {axes}; {settings['n_episodes']} episodes per grid point (evaluation seed "
    text += f"{settings['seed']})"
    search = settings.get("search")
    if settings.get("worst_case_search") and search:
        text += f"; worst-case search: {search.get('trials')} trials × {search.get('episodes')} episodes"
    return text + "."


def report_section(title: str, folder: Path, commands: Sequence[str], metrics: Sequence[str]) -> str:
    """One evaluator report as a table: the study's setup, the table, its commands and recorded versions."""
    summary = report(folder)
    recorded = "python " + " ".join(summary["command"])
    all_commands = list(commands) if recorded in commands else [*commands, recorded]
    return "\n\n".join(
        [
            f"### {title}",
            report_setup(summary) + " Each cell: median, IQM [95 % bootstrap interval] across the training seeds.",
            contenders_table(summary, metrics),
            source_block(all_commands, [folder / "robustness_summary.json"], [versions_note(summary)]),
        ]
    )


# --------------------------------------------------------------------------------------------------------------
# Benchmark reports (sb3-robust benchmark: <out>/report/summary.json)
# --------------------------------------------------------------------------------------------------------------

#: The metrics of a benchmark table, in order (those the report has; the grid's only with parameter axes)
BENCHMARK_METRICS = ("nominal_return", "cvar_return", "nominal_std", "success_rate")
#: metrics shown with three decimals whatever the size of the returns beside them
RATE_METRICS = ("success_rate",)
BENCHMARK_GRID_METRICS = ("worst_case_return", "vertex_worst_return", "search_worst_return", "normalized_auc")


def benchmark_summary(name: str) -> tuple[Path, dict[str, Any]] | None:
    """The newest report of the study ``name`` (``benchmarks/results/<name>/report*/summary.json``), if any."""
    folders = [path for path in (RESULTS / name).glob("report*") if (path / "summary.json").is_file()]
    if not folders:
        return None
    folder = max(folders, key=lambda path: int(path.name.removeprefix("report").removeprefix("_") or 1))
    with open(folder / "summary.json") as file:
        return folder, json.load(file)


def _study_env(name: str) -> tuple[Path, dict[str, Any], str] | None:
    """The newest report of a one-env study: its folder, its summary and its env (``None`` before it is run)."""
    found = benchmark_summary(name)
    if found is None:
        return None
    return found[0], found[1], next(iter(found[1]["results"]))


def _iqm(row: dict[str, Any], digits: int) -> str:
    text = fmt(row["iqm"], digits)
    if row.get("iqm_ci_low") is not None and row["iqm_ci_low"] == row["iqm_ci_low"]:  # not NaN
        text += f" [{fmt(row['iqm_ci_low'], digits)}, {fmt(row['iqm_ci_high'], digits)}]"
    return text


def _benchmark_table(data: dict[str, Any], contenders: Sequence[str] | None) -> str:
    """One env's and evaluation's table: IQM [interval] per contender and metric, and the reference ratio."""
    rows_by_model: dict[str, dict[str, Any]] = defaultdict(dict)
    seeds: dict[str, int] = {}
    for row in data["contenders"]:
        rows_by_model[row["model"]][row["metric"]] = row
        seeds[row["model"]] = int(row["n_members"])
    ratios = {row["model"]: row for row in (data.get("reference") or {}).get("ratios", [])}
    models = [m for m in rows_by_model if contenders is None or m in contenders]
    candidates = [*BENCHMARK_METRICS, *(BENCHMARK_GRID_METRICS if data["settings"].get("params") else ())]
    metrics = [m for m in candidates if any(m in rows_by_model[x] for x in models)]
    attacks = sorted(
        {m for x in models for m in rows_by_model[x] if m.startswith("strongest_attack_return")},
        key=lambda m: float(m.rsplit("=", 1)[-1]),
    )
    header = ["contender", "seeds", *(METRICS.get(m, m.replace("_", " ")) for m in metrics)]
    header += [f"strongest attack, ε = {m.rsplit('=', 1)[-1]}" for m in attacks]
    if ratios:
        header.append(f"nominal / {data['reference']['contender']}'s")
    rows = []
    for model in models:
        names = [*metrics, *attacks]
        values = [rows_by_model[model].get(m) for m in names]
        large = (
            max((abs(v["iqm"]) for m, v in zip(names, values, strict=True) if v and m not in RATE_METRICS), default=0) >= 100
        )
        digits = [3 if m in RATE_METRICS else 0 if large else 2 for m in names]
        cells = [_iqm(v, d) if v else "–" for v, d in zip(values, digits, strict=True)]
        if ratios:
            cells.append(_iqm(ratios[model], 3) if model in ratios else "–")
        rows.append([label(model), str(seeds[model]), *cells])
    return md_table(header, rows)


def _benchmark_setup(
    env_id: str,
    budget: int,
    evaluation: str,
    settings: dict[str, Any],
    trained: Sequence[int] = (),
    reports_success: bool = False,
) -> str:
    """
    What an evaluation of a benchmark played, in one sentence (``trained``: the steps each cell's runs made;
    ``reports_success``: the success rates come from the env's own ``info["is_success"]``).
    """
    steps = f"{fmt(budget)} steps per run"
    made = [steps for steps in trained if steps > 0]
    if made and max(made) < budget:  # a run that stops itself (e.g. after a number of updates): the budget is a cap
        steps = f"{fmt(min(made))}–{fmt(max(made))} steps per run (each stopped by its own rule; a cap of {fmt(budget)})"
    setup = f"`{env_id}`, {steps}; evaluation *{evaluation}*: "
    setup += f"{fmt(settings['n_episodes'])} episodes per cell from seed {settings['seed']}"
    if settings.get("params"):
        setup += "; " + "; ".join(f"`{a}` × {', '.join(f'{v:g}' for v in vs)}" for a, vs in settings["params"].items())
    if settings.get("worst_case_search"):
        setup += f"; worst-case search ({settings['search_trials']} trials × {settings['search_episodes']} episodes)"
    if not settings.get("deterministic", True):
        setup += "; actions sampled"
    if settings.get("discount", 1.0) != 1.0:
        setup += f"; returns discounted by {settings['discount']}"
    if settings.get("success_threshold") is not None:
        setup += f"; an episode returning at least {settings['success_threshold']:g} is a success"
    elif reports_success:
        setup += "; an episode is a success when the env's `info['is_success']` says so at its end"
    return setup + ". Each cell: IQM across the training seeds [95 % bootstrap interval]."


def _benchmark_verdicts(comparison: Sequence[dict[str, Any]], contenders: Sequence[str] | None) -> str | None:
    """The nominal-return comparisons of a benchmark table in one sentence: the pairs whose intervals are apart."""
    apart, overlapping = [], 0
    for row in comparison:
        pair = {row["model_a"], row["model_b"]}
        if row["metric"] != "nominal_return" or (contenders and not pair <= set(contenders)):
            continue
        if row["verdict"] == "overlap":
            overlapping += 1
        elif row["verdict"] in ("a", "b"):
            high, low = (row["model_a"], row["model_b"]) if row["verdict"] == "a" else (row["model_b"], row["model_a"])
            apart.append(f"{label(high)} above {label(low)}")
    if not apart and not overlapping:
        return None
    text = "Nominal return, intervals apart: " + ("; ".join(apart) if apart else "none")
    return text + f" ({overlapping} other pair{'s' if overlapping != 1 else ''} overlap)."


def report_row(name: str, env_id: str, evaluation: str, model: str, metric: str = "nominal_return") -> dict[str, Any]:
    """
    One row of a benchmark report's contenders table (``metric`` ``"reference"``: of its reference ratios).

    :param name: the study
    :param env_id: the env
    :param evaluation: the evaluation
    :param model: the contender
    :param metric: a metric of the contenders' table, or ``"reference"``
    :return: the row (``iqm``, ``iqm_ci_low``, ``iqm_ci_high``, ...)
    """
    found = benchmark_summary(name)
    if found is None:
        raise FileNotFoundError(f"no report of the study {name!r} in {rel(RESULTS / name)}: run its spec")
    data = found[1]["results"][env_id]["evaluations"][evaluation]
    rows = data["reference"]["ratios"] if metric == "reference" else data["contenders"]
    for row in rows:
        if row["model"] == model and (metric == "reference" or row["metric"] == metric):
            return dict(row)
    raise KeyError(f"{name}: no {metric!r} of {model!r} in {env_id} / {evaluation}")


def measured(name: str, env_id: str, evaluation: str, model: str, metric: str = "nominal_return", digits: int = 0) -> str:
    """
    One number of a benchmark report for a verdict sentence: the IQM across seeds and its 95 % interval, read from
    the report at build time (so the sentence and the table cannot disagree).

    :param name: the study
    :param env_id: the env
    :param evaluation: the evaluation
    :param model: the contender
    :param metric: a metric of the contenders' table, or ``"reference"`` (the ratio to the reference contender)
    :param digits: decimals
    :return: e.g. ``"454 [451, 454]"``
    """
    return _iqm(report_row(name, env_id, evaluation, model, metric), digits)


def benchmark_section(name: str, title: str, contenders: Sequence[str] | None = None, notes: Sequence[str] = ()) -> str:
    """
    The tables of one ``sb3-robust benchmark`` report: per env and evaluation, each contender's IQM across seeds
    with its 95 % bootstrap interval, the ratio to the reference where the spec has one, the comparisons, the
    command that made it and its versions.

    :param name: the study (its folder in ``benchmarks/results/``)
    :param title: the section's title
    :param contenders: the contenders to show (default: all, the reference included)
    :param notes: sentences under the title
    """
    found = benchmark_summary(name)
    if found is None:
        raise FileNotFoundError(f"no report of the study {name!r} in {rel(RESULTS / name)}: run its spec")
    folder, summary = found
    parts = [f"### {title}", *notes]
    for env_id, result in summary["results"].items():
        for evaluation, data in result["evaluations"].items():
            trained = [int(c.get("trained", 0)) for c in summary["cells"] if c["cell"].split(":")[1:-1] == [env_id]]
            reports_success = any(row["metric"] == "success_rate" for row in data["contenders"])
            parts += [
                _benchmark_setup(env_id, result["budget"], evaluation, data["settings"], trained, reports_success),
                _benchmark_table(data, contenders),
            ]
            verdicts = _benchmark_verdicts(data["comparison"], contenders)
            if verdicts:
                parts.append(verdicts)
    seconds = sum(float(c.get("train_seconds", 0)) + float(c.get("eval_seconds", 0)) for c in summary["cells"])
    record = [versions_note(summary), f"{len(summary['cells'])} cells, {fmt(seconds / 60, 1)} minutes of cell time"]
    if summary.get("wall_seconds"):
        record.append(f"{fmt(summary['wall_seconds'] / 60, 1)} minutes of wall time on this 2-core machine")
    parts.append(source_block([summary["command"]], [folder / "summary.json"], record))
    return "\n\n".join(parts)


# --------------------------------------------------------------------------------------------------------------
# The pages
# --------------------------------------------------------------------------------------------------------------


#: each learner of the double-integrator study and the evaluation whose optimum is its yardstick: the LQR policy
#: for the nominal learners, the PR-MDP (NR-MDP) game's optimal actor for ActionRobustDDPG trained on that game
INTEGRATOR_YARDSTICKS = {
    "ddpg": "nominal",
    "td3": "nominal",
    "gamid_td3": "nominal",
    "aeap": "nominal",
    "ar_ddpg": "pr_game",
    "ar_ddpg_nr": "nr_game",
}


def integrator_verdict() -> str | None:
    """The double integrator's verdict: each learner's cost over its own optimum's, against the goal of 1.05."""
    found = benchmark_summary("double_integrator")
    if found is None or "pr_game" not in found[1]["results"]["DoubleIntegrator-v0"]["evaluations"]:
        return None
    held, missed = [], []
    for model, evaluation in INTEGRATOR_YARDSTICKS.items():
        row = report_row("double_integrator", "DoubleIntegrator-v0", evaluation, model, "reference")
        text = f"{label(model)} {_iqm(row, 3)} ({evaluation.replace('_', ' ')})"
        (held if row["iqm"] <= 1.05 else missed).append(text)
    verdict = "**Verdict: " + ("reproduced" if not missed else f"reproduced for {len(held)} of 6 learners") + ".** "
    verdict += "Cost over the optimum of the MDP each learner solves (IQM across 5 seeds [95 % interval]; the goal "
    verdict += "≤ 1.05): " + "; ".join(held) + "."
    if missed:
        verdict += " **Not reproduced at this budget:** " + "; ".join(missed) + "."
        games = [
            f"{measured('double_integrator', 'DoubleIntegrator-v0', game, 'ddpg', 'reference', 3)} in the {kind} game"
            for game, kind in (("pr_game", "PR"), ("nr_game", "NR"))
        ]
        verdict += " DDPG, which trains for neither game, costs " + " and ".join(games) + " over those games' optima."
    return verdict


def integrator_section(contenders: Sequence[str] | None = None) -> str:
    """The double integrator's study (``benchmarks/specs/double_integrator.yml``): cost against the exact optima."""
    verdict = integrator_verdict()
    return benchmark_section(
        "double_integrator",
        "Double integrator: discounted cost against the exact optima",
        contenders,
        notes=[
            "The returns are discounted costs, negated; the last column is each run's cost over the reference's on "
            "the same 200 starts (the goal: ≤ 1.05). *nominal*: the reference is the LQR policy. *pr_game* and "
            "*nr_game*: the env plays the PR-MDP (NR-MDP) game's saddle-point adversary with α = 0.1, and the "
            "reference is that game's optimal actor (`sb3_robust.envs.action_robust_game`, dynamic programming on a "
            "state grid): against that adversary every actor costs at least the game's value, so ActionRobustDDPG, "
            "which solves that game, is scored against its optimum, not the LQR policy's. The recipe and why: "
            "{doc}`../guide/double_integrator`.",
            *([verdict] if verdict else []),
        ],
    )


def double_integrator() -> str:
    """The double-integrator guide's table: every learner against the LQR optimum."""
    return integrator_section()


def ar_ddpg() -> str:
    """Results of ActionRobustDDPG."""
    return "\n\n".join(
        [
            throughput_section(RESULTS / "throughput_pendulum_cpu.txt", "Throughput against SB3's DDPG"),
            *hopper_section(),
            *alpha_section(),
            integrator_section(["lqr", "pr_game", "nr_game", "ddpg", "ar_ddpg", "ar_ddpg_nr"]),
            *schedule_section(),
            *budget_section(),
            benchmark_section(
                "ar_ddpg_robustness",
                "Robustness on InvertedDoublePendulum-v5: body mass, joint damping, a mass × gear box",
                notes=[
                    "The original code's settings (`sb3_robust.recipes`: `tessler_pr`, `tessler_nr`, `tessler_ddpg`), "
                    "30 000 steps per run, evaluated without the adversary. Mass randomisation trains for the *mass* "
                    "axis; none of the contenders trains for *damping* (InvertedDoublePendulum-v5 has no contacts, so "
                    "friction changes nothing); *search* looks for the worst point of a mass × actuator-gear box."
                ],
            ),
        ]
    )


def compared(name: str, env_id: str, evaluation: str, model: str, baseline: str, metric: str) -> str:
    """
    How one contender's IQM stands against another's in a benchmark report: ``"above"`` or ``"below"`` where the
    two 95 % intervals are apart, ``"overlap"`` where they are not.

    :param name: the study
    :param env_id: the env
    :param evaluation: the evaluation
    :param model: the contender
    :param baseline: the contender it is set against
    :param metric: a metric of the comparisons' table
    :return: ``"above"``, ``"below"`` or ``"overlap"``
    """
    found = benchmark_summary(name)
    if found is None:
        raise FileNotFoundError(f"no report of the study {name!r} in {rel(RESULTS / name)}: run its spec")
    for row in found[1]["results"][env_id]["evaluations"][evaluation]["comparison"]:
        if row["metric"] == metric and {row["model_a"], row["model_b"]} == {model, baseline}:
            if row["verdict"] == "overlap":
                return "overlap"
            return "above" if (row["verdict"] == "a") == (row["model_a"] == model) else "below"
    raise KeyError(f"{name}: no {metric!r} comparison of {model!r} and {baseline!r} in {env_id} / {evaluation}")


#: the verdict on a robust method against its baseline, from how their intervals stand
VERDICTS = {"above": "reproduced", "overlap": "not reproduced at this budget", "below": "contradicted"}


def hopper_verdict(env_id: str) -> str:
    """The Tessler et al. claim on one locomotion task: PR-MDP and NR-MDP hold more return than DDPG over the masses."""
    name = "ar_ddpg_hopper"
    parts = []
    for model in ("ar_ddpg", "ar_ddpg_nr"):
        verdict = VERDICTS[compared(name, env_id, "main", model, "ddpg", "normalized_auc")]
        numbers = ", ".join(
            f"{METRICS[metric]} {measured(name, env_id, 'main', model, metric)} against "
            f"{measured(name, env_id, 'main', 'ddpg', metric)}"
            for metric in ("normalized_auc", "worst_case_return", "nominal_return")
        )
        parts.append(f"{label(model)}: **{verdict}** ({numbers})")
    return f"**`{env_id}`.** " + "; ".join(parts) + "."


def hopper_section() -> list[str]:
    """The paper's headline experiment: PR-MDP, NR-MDP and DDPG on Hopper-v5 and Walker2d-v5 over body masses."""
    name = "ar_ddpg_hopper"
    found = benchmark_summary(name)
    if found is None:
        return []
    verdicts = [hopper_verdict(env_id) for env_id in found[1]["results"]]
    return [
        benchmark_section(
            name,
            "Hopper-v5 and Walker2d-v5: return over body masses 0.5–2.0 (the paper's Figure 2)",
            notes=[
                "The original ActionRobustRL code's whole recipe (`sb3_robust.recipes`: `TESSLER_ORIGINAL`; "
                "`tessler_original_pr`, `tessler_original_nr`, `tessler_original_ddpg`, the last ActionRobustDDPG "
                "with α = 0, which is DDPG's update exactly), the 5 seeds of each contender trained in one process, "
                "evaluated without the adversary with every body's mass scaled by the same factor. The claim: PR-MDP "
                "and NR-MDP (α = 0.1) keep more return than DDPG as the mass moves away from nominal. Each verdict "
                "reads the normalised area (the return averaged over the mass range) against DDPG's, IQM across the "
                "seeds [95 % interval]; 'reproduced' needs the two intervals apart.",
                *verdicts,
                "At 300 000 steps (the paper trains 2 000 000) every contender's runs hop a few strides: returns of "
                "500–1 000, with wide intervals, because a run or two per contender has learned more than the others. "
                "The PR-MDP agent's point estimates lie above DDPG's on both tasks, but no interval is apart (the "
                "mass curves are below the tables). The study's wall time includes about 30 minutes during which the "
                "machine also ran the test suite.",
            ],
        )
    ]


#: the α study's contenders: α = 0 is DDPG's update (shared by both mixtures), then PR-MDP and NR-MDP at each α
ALPHAS = (0.0, 0.05, 0.1, 0.2, 0.3)


IQM_KEYS = ("iqm", "iqm_ci_low", "iqm_ci_high")


def _alpha_contender(mixture: str, alpha: float) -> str:
    """The α study's contender of ``mixture`` (``"pr"``, ``"nr"``) at ``alpha``."""
    return "alpha_0" if alpha == 0 else f"{mixture}_{alpha:g}"


def alpha_section() -> list[str]:
    """The paper's Figure 1 shape (``benchmarks/specs/ar_ddpg_alpha.yml``): return at each mass against α."""
    name = "ar_ddpg_alpha"
    found = _study_env(name)
    if found is None:
        return []
    folder, _, env_id = found
    with open(folder / env_id / "main" / "benchmark_per_cell.csv") as file:
        cells = [
            row
            for row in csv.DictReader(file)
            if row["source"] == "grid" and float(row["noise_prob"]) == 0.0 and row["attack"] == "none"
        ]
    found_at = {(row["model"], float(row["body_mass"])): row for row in cells}
    masses = sorted({mass for _, mass in found_at})
    header = ["α", *(f"{mixture} at mass × {mass:g}" for mixture in ("PR", "NR") for mass in masses)]
    rows = []
    for alpha in ALPHAS:
        row = [f"{alpha:g}"]
        for mixture in ("pr", "nr"):
            for mass in masses:
                at = found_at.get((_alpha_contender(mixture, alpha), mass))
                row.append(_iqm({key: float(at[key]) for key in IQM_KEYS}, 0) if at else "–")
        rows.append(row)
    notes = [
        "Each cell: the IQM of the episode returns of the 5 seeds at that mass [95 % bootstrap interval]; α = 0 is "
        "DDPG's update, the same run for both columns. The paper's Figure 1: the nominal return falls slowly with "
        "α while the return at shifted masses rises up to a moderate α."
    ]
    return [
        benchmark_section(name, f"α on {env_id}: return at nominal and shifted mass (the paper's Figure 1)", notes=notes),
        md_table(header, rows),
    ]


def budget_section() -> list[str]:
    """The second explanation tested of ActionRobustDDPG's distance to its game's optimum: three times the budget."""
    name = "double_integrator_budget"
    if benchmark_summary(name) is None:
        return []
    parts = []
    for model, game, kind in (("ar_ddpg", "pr_game", "PR"), ("ar_ddpg_nr", "nr_game", "NR")):
        longer = report_row(name, "DoubleIntegrator-v0", game, model, "reference")
        before = measured("double_integrator", "DoubleIntegrator-v0", game, model, "reference", 3)
        parts.append(
            f"the {kind}-MDP agent costs {_iqm(longer, 3)} times its game's optimum at 150 000 steps, against {before} "
            f"at 50 000 ({'within' if longer['iqm'] <= 1.05 else 'still above'} the goal of 1.05)"
        )
    verdict = "With three times the steps " + "; ".join(parts) + "."
    cross = measured(name, "DoubleIntegrator-v0", "pr_game", "ar_ddpg_nr", "reference", 3)
    verdict += (
        " Neither the budget nor the adversary's schedule (above) brings ActionRobustDDPG to its game's optimum; in "
        f"the PR game even the NR-MDP agent, which trains for the other game, costs less ({cross})."
    )
    return [
        benchmark_section(
            name,
            "Double integrator, the other explanation: the budget",
            notes=[
                "The PR-MDP and NR-MDP agents of the study above with the same recipes at 150 000 steps per run, the "
                "5 seeds of each trained in one process, each scored against its own game's optimal actor.",
                verdict,
            ],
        )
    ]


def schedule_section() -> list[str]:
    """The first explanation tested of ActionRobustDDPG's distance to its game's optimum: N = 1 (none before it ran)."""
    name = "double_integrator_ar_ddpg"
    if benchmark_summary(name) is None:
        return []
    n1 = report_row(name, "DoubleIntegrator-v0", "main", "ar_ddpg_n1", "reference")
    n10 = measured("double_integrator", "DoubleIntegrator-v0", "pr_game", "ar_ddpg", "reference", 3)
    verdict = (
        f"With N = 1 the PR-MDP agent costs {_iqm(n1, 3)} times the PR game's optimum, against {n10} with the default "
        f"N = 10: the adversary's schedule {'explains' if n1['iqm'] <= 1.05 else 'does not explain'} the gap"
        + ("." if n1["iqm"] <= 1.05 else " (the other explanation to test is the budget).")
    )
    return [
        benchmark_section(
            name,
            "Double integrator, one explanation: the adversary's schedule",
            notes=["The PR-MDP agent of the study above with N = 1 actor step per adversary step.", verdict],
        )
    ]


def ensembles_section(algos: Sequence[str]) -> str:
    """The ensembles' studies (``benchmarks/specs/ensembles_*.yml``): HalfCheetah-v5 and FetchReach-v4 with HER."""
    return "\n\n".join(
        [
            benchmark_section(
                "ensembles_half_cheetah",
                "HalfCheetah-v5, 30 000 steps",
                algos,
                notes=[
                    "[64, 64] networks, each final policy on 10 episodes; the learning curves (5 episodes every "
                    "2 500 steps) are in the report's `HalfCheetah-v5/learning_curves.png`."
                ],
            ),
            benchmark_section(
                "ensembles_fetch_reach",
                "FetchReach-v4 with HER",
                algos,
                notes=[
                    "Sparse reward (−1 per step away from the goal, 50 steps), [64, 64] networks, normalised "
                    "observations; each final policy on 20 episodes. The learning curves (20 episodes every 1 000 "
                    "steps) are in the report's `FetchReach-v4/learning_curves.png`."
                ],
            ),
        ]
    )


#: the ensembles' studies at 200 000 steps (benchmarks/specs/ensembles_*_200k.yml)
ENSEMBLE_STUDIES = ("ensembles_half_cheetah_200k", "ensembles_hopper_200k")
#: what else ran on the machine during a study (its wall and training times include it)
ENSEMBLE_NOTES = {
    "ensembles_half_cheetah_200k": [
        "The machine ran a few short tests during the study's first minutes, and another study during the last "
        "GamidTD3 run's final 8 minutes (that run's 25 minutes is the longest)."
    ]
}


def _apart(row: dict[str, Any], other: dict[str, Any], key: str) -> str:
    """``"above"``/``"below"``/``"overlap"``: how ``row``'s 95 % interval of ``key`` stands against ``other``'s."""

    def interval(of: dict[str, Any]) -> dict[str, float]:
        return {"iqm_ci_low": of[f"{key}_ci_low"], "iqm_ci_high": of[f"{key}_ci_high"]}

    return _side(interval(row), interval(other))


def compute_of(name: str, env_id: str) -> dict[str, dict[str, Any]]:
    """A benchmark report's training time and return per contender (the report's ``compute``), by contender."""
    found = benchmark_summary(name)
    if found is None:
        raise FileNotFoundError(f"no report of the study {name!r} in {rel(RESULTS / name)}: run its spec")
    return {row["model"]: row for row in found[1]["results"][env_id]["evaluations"]["main"].get("compute", [])}


def _of(row: dict[str, Any], key: str, digits: int, scale: float = 1.0) -> str:
    """``IQM [interval]`` of ``key`` in a report's ``compute`` row (``train_seconds`` or ``nominal_return``)."""
    suffixes = {"iqm": "", "iqm_ci_low": "_ci_low", "iqm_ci_high": "_ci_high"}
    return _iqm({name: row[key + suffix] * scale for name, suffix in suffixes.items()}, digits)


def _minutes(row: dict[str, Any]) -> str:
    """A contender's training time per run in minutes, IQM [95 % interval]."""
    return _of(row, "train_seconds", 1, 1 / 60)


def ensemble_verdict(name: str, env_id: str, algo: str) -> str:
    """
    The seed deck's claim for one ensemble on one task, from the intervals: GamidTD3's return at least TD3's;
    AEAP's return-versus-compute trade-off (no other agent both returns more and trains faster).
    """
    numbers = f"{measured(name, env_id, 'main', algo)} against TD3's {measured(name, env_id, 'main', 'td3')}"
    side = compared(name, env_id, "main", algo, "td3", "nominal_return")
    if algo == "gamid_td3":
        return f"The claim that {label(algo)} returns at least as much as TD3: **{VERDICTS[side]}** ({numbers})."
    rows = compute_of(name, env_id)
    mine = rows[algo]
    dominated, resolved = [], []
    for other, row in rows.items():
        if other == algo:
            continue
        returns, time = _apart(mine, row, "nominal_return"), _apart(mine, row, "train_seconds")
        if returns == "below" and time == "above":
            dominated.append(label(other))
        elif returns == "above" or time == "below":
            resolved.append(label(other))
    if dominated:
        verdict = f"contradicted** ({', '.join(dominated)} returns more in less time, both intervals apart"
    elif len(resolved) == len(rows) - 1:
        verdict = "reproduced** (against every other agent it returns more or trains faster, the intervals apart"
    else:
        verdict = "not reproduced at this budget** (no agent dominates it, but the intervals do not separate it"
    times = "; ".join(f"{label(model)} {_minutes(row)}" for model, row in rows.items())
    return (
        f"The claim of a return-versus-compute trade-off for {label(algo)} (no other agent both returns more and "
        f"trains faster): **{verdict}); "
        f"return {numbers}; training minutes per run: {times}."
    )


def ensembles_200k_section(algo: str) -> list[str]:
    """The ensembles' studies at 200 000 steps: the return table, the verdict on ``algo``'s claim, the training time."""
    parts = []
    for name in ENSEMBLE_STUDIES:
        found = benchmark_summary(name)
        if found is None:
            continue
        env_id = next(iter(found[1]["results"]))
        parts.append(
            benchmark_section(
                name,
                f"{env_id}, 200 000 steps",
                notes=[
                    "GamidTD3 (K = 3) and AEAP (its conservative preset, N = 3) against TD3, [64, 64] networks "
                    "(`sb3_robust.recipes`: `ensemble_*`), 5 seeds each, the training seeds 0–4 and evaluation "
                    "episodes from seed 10 000; each final policy on 10 episodes. The training time is each run's "
                    "`learn()` (learning-curve evaluations included), two runs at a time on the 2 cores, one thread "
                    f"each: the report's `{env_id}/main/benchmark_compute.png` plots return against it.",
                    *ENSEMBLE_NOTES.get(name, ()),
                    ensemble_verdict(name, env_id, algo),
                ],
            )
        )
    return parts


#: the pruning ablation's contenders (benchmarks/specs/aeap_pruning.yml), without pruning first
PRUNING_MODES = {"aeap_none": "none", "aeap_p": "+P", "aeap_r": "+R", "aeap_pr": "+PR"}


def pruning_verdict(name: str, env_id: str) -> str:
    """The ablation's claim, from the intervals: pruning (+PR) saves training time without losing return."""
    rows = compute_of(name, env_id)
    full, none = rows["aeap_pr"], rows["aeap_none"]
    returns, time = _apart(full, none, "nominal_return"), _apart(full, none, "train_seconds")
    if returns == "below" or time == "above":
        verdict = "contradicted"
    elif time == "below":
        verdict = "reproduced"
    else:
        verdict = "not reproduced at this budget"
    numbers = "; ".join(
        f"{mode} return {_of(row, 'nominal_return', 0)} in {_minutes(row)} min"
        for model, mode in PRUNING_MODES.items()
        if (row := rows.get(model))
    )
    return f"Pruning (+PR) saves training time without losing return: **{verdict}** ({numbers})."


def pruning_section() -> list[str]:
    """AEAP's pruning ablation: the return and training time of none, +P, +R, +PR, and the actors each run kept."""
    name = "aeap_pruning"
    found = _study_env(name)
    if found is None:
        return []
    folder, summary, env_id = found
    rows = []
    pruning = summary["results"][env_id].get("pruning")
    if pruning:
        with open(folder / pruning) as file:
            last: dict[tuple[str, str], dict[str, str]] = {}
            for row in csv.DictReader(file):
                last[row["model"], row["seed"]] = row
        for model, mode in PRUNING_MODES.items():
            kept = [int(row["n_active"]) for (m, _), row in sorted(last.items()) if m == model]
            rows.append([mode, ", ".join(map(str, kept))])
    parts = [
        benchmark_section(
            name,
            f"The pruning ablation on {env_id} (none, +P, +R, +PR)",
            notes=[
                "AEAP's conservative preset (N = 3, c = 1.0, κ = 10 000) with the performance test alone (+P), the "
                "redundancy test alone (+R), both (+PR, the paper's AEAP) or neither, 5 seeds each, each final policy "
                "on 10 episodes; the training time is each run's `learn()`, two runs at a time on the 2 cores.",
                pruning_verdict(name, env_id),
            ],
        )
    ]
    if rows:
        parts += ["Active actors at the end of each run (seeds 0–4):", md_table(["pruning", "actors kept"], rows)]
    return parts


def gamid_td3() -> str:
    """Results of GamidTD3."""
    path = RESULTS / "throughput_ensembles_cpu.txt"
    blocks = [block for block in text_blocks(path) if any("gamid_td3" in c for c in block.commands)]
    return "\n\n".join(
        [
            _throughput_of(path, blocks, "Throughput against SB3's TD3"),
            *ensembles_200k_section("gamid_td3"),
            ensembles_section(["td3", "gamid_td3"]),
            integrator_section(["lqr", "td3", "gamid_td3"]),
        ]
    )


def _throughput_of(path: Path, blocks: Sequence[TextBlock], title: str) -> str:
    """The throughput section of some runs of a text print."""
    parts = []
    for block in blocks:
        tables = text_tables(block.lines)
        header, rows = tables[0]
        parts.append(md_table(header, ([label(row[0]), *row[1:]] for row in rows)))
        if len(tables) > 1:
            header, rows = tables[1]
            parts.append("One action on one observation, in µs:")
            parts.append(md_table(["contender", *header[1:]], ([label(row[0]), *row[1:]] for row in rows)))
        setup = [f"`{line}`" for line in block.lines if "algo=" in line]
        parts.append(source_block(block.commands, [path], block.record + setup))
    return f"### {title}\n\n" + "\n\n".join(parts)


def aeap() -> str:
    """Results of AEAP."""
    path = RESULTS / "throughput_ensembles_cpu.txt"
    blocks = [block for block in text_blocks(path) if any("--algo aeap" in c for c in block.commands)]
    pruning = []
    for prune_path in sorted((RESULTS / "ensembles" / "half_cheetah").glob("*_pruning.csv")):
        with open(prune_path) as file:
            for row in csv.DictReader(file):
                active = json.loads(row["active"])
                redundant = len(json.loads(row["redundancy"]))
                low = len(json.loads(row["performance"]))
                pruning.append(
                    [label(row["algo"]), row["seed"], fmt(int(row["timestep"])), str(len(active)), str(low), str(redundant)]
                )
    di_labels = {
        "double_integrator_ensembles.txt:0:aeap": 'AEAP, conservative, `target_actor="random"`',
        "double_integrator_ensembles.txt:1:aeap": 'AEAP, conservative, `target_actor="max"`',
    }
    return "\n\n".join(
        [
            _throughput_of(path, blocks, "Throughput against SB3's TD3"),
            *ensembles_200k_section("aeap_conservative"),
            *pruning_section(),
            ensembles_section(["td3", "aeap_conservative", "aeap_aggressive"]),
            "### Pruning rounds (HalfCheetah-v5, aggressive preset)",
            md_table(["agent", "seed", "step", "active after", "pruned: performance", "pruned: redundancy"], pruning),
            f"Data: `{rel(RESULTS / 'ensembles' / 'half_cheetah')}/*_pruning.csv` (every round's values), made by "
            f"the former `benchmarks/ensembles.py` (`git checkout {SCRIPTS_COMMIT}`; `benchmarks/specs/"
            "ensembles_half_cheetah.yml` runs the study now, and its report does not record the pruning rounds).",
            integrator_section(["lqr", "td3", "aeap"]),
            # the choice of target_actor="max" in the recipe: the run with the default "random" beside it
            double_integrator_section(["aeap"], ["double_integrator_ensembles.txt"], di_labels),
        ]
    )


def cvar_reinforce() -> str:
    """Results of CVaRReinforce and CVaRActorCritic on the Random Barrier world."""
    parts = [
        benchmark_section(
            "random_barrier_route_choice",
            "The route decision",
            notes=[
                "Every trained policy plays 10 000 episodes sampling its actions (*sampled*) and 10 000 greedily "
                "(*greedy*). The CVaR 10 % is the mean of each run's worst tenth of returns: a crash of the straight "
                "route returns −65, the detour 415."
            ],
        )
    ]
    parts.append(
        benchmark_section(
            "random_barrier_world",
            "The navigation world",
            notes=[
                "The same methods and evaluations in the world itself (200 000 steps per run): a crash into the red "
                "wall returns about −65, the straight route 470, the detour about 415."
            ],
        )
    )
    parts.append(protocol_section())
    parts += protocol_variants_section()
    parts.append(throughput_section(RESULTS / "random_barrier" / "throughput_cpu.txt", "Throughput"))
    return "\n\n".join(parts)


BARRIER = "sb3_robust/RandomBarrier-v0"


def protocol_section() -> str:
    """The Random Barrier report's own experiment (its Table 1) in the world, with the verdict."""
    name = "random_barrier_protocol"
    std = {m: report_row(name, BARRIER, "main", m, "nominal_std")["iqm"] for m in ("reinforce", "var", "cvar")}

    def number(model: str, metric: str, digits: int = 0) -> str:
        return measured(name, BARRIER, "main", model, metric, digits)

    verdict = (
        "**Verdict: not reproduced at the report's budget.** The report's Table 1 has the risk-sensitive policy's "
        "return std at 1.00 against the risk-neutral one's 59.55 (a ratio of 0.017). With the report's own protocol "
        f"the return std is {number('var', 'nominal_std', 1)} for VaR and {number('cvar', 'nominal_std', 1)} for CVaR "
        f"against REINFORCE's {number('reinforce', 'nominal_std', 1)}: ratios of {std['var'] / std['reinforce']:.2f} "
        f"and {std['cvar'] / std['reinforce']:.2f}, not ≤ 0.1. The constrained policies do crash less, by little: "
        f"success rates {number('var', 'success_rate', 3)} (VaR) and {number('cvar', 'success_rate', 3)} (CVaR) "
        f"against {number('reinforce', 'success_rate', 3)}. Every policy drives the straight route, whose crashes "
        "(3 % of the episodes, the hidden wall) keep the std near 90 whatever the method; the CVaR policy is the most "
        "deterministic of the three (its std is that of the straight route alone)."
    )
    return benchmark_section(
        name,
        "The report's own protocol in the world",
        notes=[
            "The Random Barrier report's experiment as it describes it (`benchmarks/specs/random_barrier_protocol.yml`; "
            "`sb3_robust.recipes`: `CHOW_PROTOCOL`): a linear softmax policy on the 5 observations, started with a goal "
            "bias (the *up* logit at +2), plain gradient steps, 1 000 episodes per update for 10 updates, "
            "ζ₁(k) = 0.01/(k+1)^0.65 for λ and ζ₂(k) = 0.01/(k+1)^0.55 for θ, λ₀ = 100, Θ = [−100, 100], γ = 1, the "
            "rewards unscaled; the same warm start for REINFORCE, the VaR constraint P(return < 300) ≤ 1 % and "
            "CVaR₀.₉₅ of the cost ≤ −300; 10 seeds, each final policy run 10 000 times with sampled actions.",
            verdict,
        ],
    )


#: RobustDQN's study in the Random Barrier world (success against the wall's frequency)
WORLD = "robust_dqn_world"


def _success_cells(name: str, env_id: str, param: str) -> dict[tuple[str, float], dict[str, float]]:
    """A benchmark's success rate per contender and value of ``param``: IQM across seeds and its interval."""
    found = benchmark_summary(name)
    if found is None:
        raise FileNotFoundError(f"no report of the study {name!r} in {rel(RESULTS / name)}: run its spec")
    folder = found[0] / env_id.replace("/", "-") / "main"
    with open(folder / "benchmark_success_per_cell.csv") as file:
        return {
            (row["model"], float(row[param])): {key: float(row[key]) for key in IQM_KEYS}
            for row in csv.DictReader(file)
            if row["source"] == "grid" and row["attack"] == "none"
        }


#: the two explanations tested of the world study's result, and what each changes
WORLD_EXPLANATIONS = {
    "robust_dqn_world_frequent": "the wall five times as frequent in training (0.15 per step)",
    "robust_dqn_world_long": "twice the steps (300 000 per run)",
}


def _side(model: dict[str, float], other: dict[str, float]) -> str:
    """``"above"``, ``"below"`` or ``"overlap"``: how one 95 % interval stands against another."""
    if model["iqm_ci_low"] > other["iqm_ci_high"]:
        return "above"
    if model["iqm_ci_high"] < other["iqm_ci_low"]:
        return "below"
    return "overlap"


def world_explanations(before: dict[tuple[str, float], dict[str, float]]) -> list[str]:
    """Each explanation study's tables, and what it changed: success at the most frequent wall, against the study's."""
    lines = []
    for name, change in WORLD_EXPLANATIONS.items():
        if benchmark_summary(name) is None:
            continue
        cells = _success_cells(name, BARRIER, "wall_prob")
        most = max(factor for _, factor in cells)
        parts = [
            f"{label(model)} {_iqm(cells[(model, most)], 3)} (before: {_iqm(before[(model, most)], 3)})"
            for model in ("dqn", "dqn_dr", "robust_dqn")
        ]
        side = _side(cells[("robust_dqn", most)], cells[("dqn", most)])
        line = (
            f"Success with the wall {most:g} times as frequent as the world's: " + "; ".join(parts) + ". RobustDQN "
            f"against DQN: {side}."
        )
        lines.append(benchmark_section(name, f"Random Barrier world, one explanation: {change}", notes=[line]))
    return lines


def world_verdict(cells: dict[tuple[str, float], dict[str, float]]) -> str:
    """Ince et al.'s claim in the world: RobustDQN reaches the goal more often than DQN when walls are frequent."""
    most = max(factor for _, factor in cells)
    robust = cells[("robust_dqn", most)]
    parts = [
        f"against {label(baseline)} ({_iqm(cells[(baseline, most)], 3)}): "
        f"**{VERDICTS[_side(robust, cells[(baseline, most)])]}**"
        for baseline in ("dqn", "dqn_dr")
    ]
    return (
        f"**Verdict** (the claim: with ten intruders, 80 % success against 60 % for plain RL). With the wall "
        f"{most:g} times as frequent as the world's (0.03 per step), RobustDQN reaches the goal in {_iqm(robust, 3)} of its "
        "episodes; " + "; ".join(parts) + "."
    )


def world_section() -> list[str]:
    """RobustDQN's success against the obstacles' frequency in the Random Barrier world (robust_dqn_world.yml)."""
    if benchmark_summary(WORLD) is None:
        return []
    cells = _success_cells(WORLD, BARRIER, "wall_prob")
    models = list(dict.fromkeys(model for model, _ in cells))
    factors = sorted({factor for _, factor in cells})
    rows = [[label(model), *(_iqm(cells[(model, f)], 3) if (model, f) in cells else "–" for f in factors)] for model in models]
    return [
        benchmark_section(
            WORLD,
            "Random Barrier world: success as the wall turns up more often",
            notes=[
                "The wall appears on the way at any step with probability 0.03 (`wall_mode: step`) and is seen from then "
                "on. DQN trains at that probability; DQN + domain randomisation and RobustDQN (observation adversary "
                "of budget 0.02, Barron's loss with α = 1, EPOpt's worst 20 %) train with it × U[0.5, 4] per episode. "
                "Every one uses the recipe that reaches the goal (`sb3_robust.recipes`: `INCE_WORLD`, the rewards "
                "scaled by 0.01 for training only) and is evaluated greedily, 100 episodes per wall frequency; a "
                "success is an episode that reaches the goal (a return > 0)."
            ],
        ),
        "Success rate against the wall's frequency (× the training probability 0.03), IQM across the seeds [95 % interval]:",
        md_table(["contender", *(f"× {f:g}" for f in factors)], rows),
        world_verdict(cells),
        *world_explanations(cells),
    ]


#: the two explanations tested of the protocol's result: what each variant changes
PROTOCOL_VARIANTS = {
    "_scaled": "the rewards scaled by 0.01 (the report's suggestion: λ's step, a probability, is small beside "
    "returns of hundreds)",
    "_long": "30 updates instead of 10",
}


def protocol_variants_section() -> list[str]:
    """The two explanations of the protocol's result (``random_barrier_protocol_variants.yml``), each against it."""
    name = "random_barrier_protocol_variants"
    if benchmark_summary(name) is None:
        return []
    lines = []
    for variant, change in PROTOCOL_VARIANTS.items():
        std = {m: report_row(name, BARRIER, "main", m + variant, "nominal_std")["iqm"] for m in ("reinforce", "var", "cvar")}

        def number(model: str, metric: str, digits: int, variant: str = variant) -> str:
            return measured(name, BARRIER, "main", model + variant, metric, digits)

        ratios = {m: std[m] / std["reinforce"] for m in ("var", "cvar")}
        holds = [m.upper() for m, ratio in ratios.items() if ratio <= 0.1]
        lines.append(
            f"**With {change}:** the return std is {number('var', 'nominal_std', 1)} for VaR and "
            f"{number('cvar', 'nominal_std', 1)} for CVaR against REINFORCE's {number('reinforce', 'nominal_std', 1)} "
            f"(ratios {ratios['var']:.2f} and {ratios['cvar']:.2f}: "
            + (f"≤ 0.1 for {' and '.join(holds)}" if holds else "not ≤ 0.1")
            + f"); success rates {number('var', 'success_rate', 3)} (VaR), {number('cvar', 'success_rate', 3)} (CVaR) "
            f"and {number('reinforce', 'success_rate', 3)} (REINFORCE); mean return "
            f"{number('var', 'nominal_return', 1)}, {number('cvar', 'nominal_return', 1)} and "
            f"{number('reinforce', 'nominal_return', 1)}."
        )
    return [
        benchmark_section(
            name,
            "The protocol's result, two explanations tested",
            notes=[
                "The protocol above with one change each, for REINFORCE, VaR and CVaR alike (`sb3_robust.recipes`: "
                "`CHOW_VARIANTS`; `chow_<method>_scaled`, `chow_<method>_long`), 5 seeds, each final policy run "
                "10 000 times with sampled actions.",
                *lines,
            ],
        )
    ]


#: RobustDQN's claims on CartPole, each a metric of one evaluation: the worst case over the pole box (grid and
#: search), and the return under the strongest attack at the adversary's own training budget
CARTPOLE_CLAIMS = {
    "overall_worst_return": ("pole", "the worst case over the pole box (grid and search)"),
    "strongest_attack_return@eps=0.05": ("attacks", "the return under the strongest attack at ε = 0.05"),
}


def cartpole_verdict() -> str:
    """RobustDQN against DQN and DQN + domain randomisation on CartPole, per claim, from the report's intervals."""
    name, env_id = "robust_dqn_cartpole", "CartPole-v1"
    parts = []
    for metric, (evaluation, what) in CARTPOLE_CLAIMS.items():
        against = [
            f"{label(baseline)} {measured(name, env_id, evaluation, baseline, metric)}: "
            f"**{VERDICTS[compared(name, env_id, evaluation, 'robust_dqn', baseline, metric)]}**"
            for baseline in ("dqn", "dqn_dr")
        ]
        parts.append(
            f"On {what}, RobustDQN {measured(name, env_id, evaluation, 'robust_dqn', metric)} against " + "; ".join(against)
        )
    return "**Verdict.** " + ". ".join(parts) + "."


#: how one interval stands against another, in words
SIDES_OF = {"above": "above", "below": "below", "overlap": "overlaps"}
#: how RobustDQN's interval stands against another contender's, in words
SIDES = {"above": "RobustDQN's interval lies above", "below": "RobustDQN's interval lies below", "overlap": "they overlap"}

#: the explanations tested of the CartPole result: each study's title, what it changed, and how its sentence starts
CARTPOLE_EXPLANATIONS = {
    "robust_dqn_cartpole_range": (
        "the evaluation range",
        "The runs of the study above, evaluated only inside the box the randomised contenders train on (pole length "
        "and mass × 0.5 … 2), 10 episodes per point from new evaluation seeds.",
        "Inside the training box",
    ),
    "robust_dqn_cartpole_slow": (
        "the learning rate",
        "DQN, DQN + domain randomisation and RobustDQN as in the study above with a learning rate ten times smaller "
        "(2.3e-4; `sb3_robust.recipes`: `INCE_CARTPOLE_SLOW`), 5 seeds.",
        "With the smaller learning rate",
    ),
}


def cartpole_explanations() -> list[str]:
    """The explanation studies of the CartPole result run so far, each against the study's own numbers."""
    study, env_id = "robust_dqn_cartpole", "CartPole-v1"
    sections = []
    for name, (title, note, lead) in CARTPOLE_EXPLANATIONS.items():
        if benchmark_summary(name) is None:
            continue

        def now_and_before(model: str, metric: str, name: str = name) -> str:
            before = measured(study, env_id, "pole", model, metric)
            return f"{measured(name, env_id, 'pole', model, metric)} (in the study: {before})"

        parts = []
        for metric, what in (("overall_worst_return", "worst case (grid and search)"), ("nominal_return", "nominal return")):
            against = [
                f"{label(baseline)} {now_and_before(baseline, metric)}: "
                f"{SIDES[compared(name, env_id, 'pole', 'robust_dqn', baseline, metric)]}"
                for baseline in ("dqn", "dqn_dr")
            ]
            parts.append(f"RobustDQN's {what} is {now_and_before('robust_dqn', metric)}; " + "; ".join(against))
        line = f"{lead}, " + ". ".join(parts) + "."
        sections.append(benchmark_section(name, f"CartPole-v1, one explanation: {title}", notes=[note, line]))
    return sections


#: RobustDQN's ablations at the smaller learning rate, set against the study of that learning rate
SLOW_ABLATIONS = ("robust_dqn_cartpole_slow_ablations", "robust_dqn_cartpole_slow")


def slow_ablations_section() -> list[str]:
    """The three ablations at the smaller learning rate: each one's worst case against RobustDQN's, DQN's and DR's."""
    name, study = SLOW_ABLATIONS
    env_id, metric = "CartPole-v1", "overall_worst_return"
    if benchmark_summary(name) is None or benchmark_summary(study) is None:
        return []
    baselines = {model: report_row(study, env_id, "pole", model, metric) for model in ("robust_dqn", "dqn", "dqn_dr")}
    parts = []
    for model in ("adversary_only", "barron_only", "worst_fraction_only"):
        row = report_row(name, env_id, "pole", model, metric)
        sides = "; ".join(f"{SIDES_OF[_side(row, other)]} {label(base)}'s" for base, other in baselines.items())
        parts.append(f"{label(model)} {_iqm(row, 0)} ({sides})")
    line = (
        "Worst case over the pole box (grid and search), against the study of that learning rate (RobustDQN "
        + ", DQN ".join(_iqm(baselines[m], 0) for m in ("robust_dqn", "dqn"))
        + f", DQN + domain randomisation {_iqm(baselines['dqn_dr'], 0)}): "
        + "; ".join(parts)
        + "."
    )
    note = (
        "RobustDQN's three ablations (the adversary alone; Barron's loss alone; EPOpt's worst fraction alone, on the "
        "randomised pole) with the learning rate of the explanation above (2.3e-4; `sb3_robust.recipes`: "
        "`ince_cartpole_slow_*`), 5 seeds, the same evaluation, so the rows read with that study's."
    )
    return [benchmark_section(name, "CartPole-v1 at the smaller learning rate: the ablations", notes=[note, line])]


def robust_dqn() -> str:
    """Results of RobustDQN."""
    return "\n\n".join(
        [
            guard_section(),
            *world_section(),
            benchmark_section(
                "robust_dqn_cartpole",
                "CartPole-v1: pole length × mass, and observation attacks",
                notes=[
                    "Evaluation *pole*: a grid of pole lengths × masses with a worst-case search over the same box. "
                    "Evaluation *attacks*: at the nominal parameters, the strongest of uniform noise, FGSM and PGD "
                    "(5 steps, against the Q-network) at each L∞ budget, in observation units.",
                    cartpole_verdict(),
                ],
            ),
            *cartpole_explanations(),
            *slow_ablations_section(),
            benchmark_section(
                "robust_dqn_barrier",
                "Random Barrier under raised wall probability",
                notes=[
                    "Trained at the wall probability 0.03 (DQN), or with it × U[0.5, 4] per episode (DQN + domain "
                    "randomisation, RobustDQN), and evaluated as the wall turns up more often (× 1 … 10)."
                ],
            ),
        ]
    )


def guard_section() -> str:
    """Training throughput with and without the divergence guard (``benchmarks/guard_overhead.py``'s JSON)."""
    path = RESULTS / "guard_overhead.json"
    with open(path) as file:
        data = json.load(file)
    names = {"ar_ddpg": "ActionRobustDDPG", "robust_dqn": "RobustDQN", "td3": "TD3"}
    rows = [
        [
            names.get(r["algo"], r["algo"]),
            r["env"],
            fmt(r["median_steps_per_s_without"]),
            fmt(r["median_steps_per_s_with"]),
            f"{100 * r['estimated_overhead']:.2f} %",
        ]
        for r in data["results"]
    ]
    settings = data["settings"]
    note = ", ".join(f"{key} {settings[key]}" for key in ("torch", "stable_baselines3", "python", "machine", "threads"))
    command = "python benchmarks/guard_overhead.py --rounds 5 --steps 1000 --algos ar_ddpg robust_dqn td3"
    return "\n\n".join(
        [
            "### Throughput and the divergence guard's cost",
            md_table(["algorithm", "env", "steps/s, guard off", "steps/s, guard on", "guard's estimated overhead"], rows),
            source_block([command], [path], [f"{note} (torch threads)"]),
        ]
    )


_TRUE_WORST = re.compile(r"true worst return ([\d.]+) at \(([\d.]+), ([\d.]+)\), dip width ([\d.]+), box (\{.*\})")
_GRID_ROW = re.compile(r"k =\s*(\d+):\s*(\d+) episodes, worst\s*([\d.]+)")
_SEARCH_ROW = re.compile(r"(\w+)\s+(\d+) trials:\s*(\d+) episodes, worst\s*([\d.]+) \[([\d.]+), ([\d.]+)\] over (\d+) seeds")
SAMPLERS = {"cmaes": "CMA-ES", "tpe": "TPE", "random": "random"}


def evaluation() -> str:
    """What the worst-case search finds against a grid (``benchmarks/evaluation.py search``'s print)."""
    path = RESULTS / "evaluation_search.txt"
    text = path.read_text()
    match = _TRUE_WORST.search(text)
    if match is None:
        raise ValueError(f"{rel(path)}: no 'true worst return' line")
    worst, centre_x, centre_y, width, box_text = match.groups()
    box = " x ".join(f"[{low}, {high}]" for low, high in ast.literal_eval(box_text).values())
    grid = [[f"{k} x {k}", episodes, found] for k, episodes, found in _GRID_ROW.findall(text)]
    search = [
        [SAMPLERS.get(sampler, sampler), trials, episodes, f"{median} [{low}, {high}]"]
        for sampler, trials, episodes, median, low, high, _ in _SEARCH_ROW.findall(text)
    ]
    seeds = sorted({row[-1] for row in _SEARCH_ROW.findall(text)})
    if not grid or not search:
        raise ValueError(f"{rel(path)}: no grid or search rows")
    return "\n\n".join(
        [
            "### What a search finds, against a grid",
            f"A one-step env whose return is $100\\,(1 - e^{{-r^2 / (2 \\cdot {width}^2)}})$, $r$ the distance of "
            f"`(mass, drag)` to `({centre_x}, {centre_y})`: 100 far from a narrow dip that lies off every grid below, "
            f"in the box `{box}` (mass x drag). The true worst return is {worst}. A `k x k` grid (one episode per "
            "point) finds:",
            md_table(["grid", "episodes", "worst return found"], grid),
            "The search after a 3 x 3 grid, trials of one episode; episodes = 9 (grid) + trials + 1 (re-evaluation); "
            f"the worst return is `search_worst_return`, the median over {' / '.join(seeds)} seeds [min, max]. The "
            "env's return depends on the parameters alone, so the spread is the sampler's; other optuna or cmaes "
            "versions can propose other points.",
            md_table(["sampler", "trials", "episodes", "worst return: median [min, max]"], search),
            source_block(["python benchmarks/evaluation.py search            # --seeds 5 by default"], [path]),
        ]
    )


MULTISEED_ALGOS = {
    "ddpg": "DDPG",
    "td3": "TD3",
    "ar_ddpg": "ActionRobustDDPG (PR)",
    "dqn": "DQN",
    "robust_dqn": "RobustDQN (dueling, no adversary)",
}


def _throughput_rows(paths: Sequence[Path]) -> list[list[str]]:
    """Per algorithm, net and S: median agent-steps/s, the median ratio to one model [min, max], memory per agent."""
    rows = []
    for path in paths:
        with open(path) as file:
            rows += list(csv.DictReader(file))
    cells: dict[tuple[str, str, str, int], list[dict[str, str]]] = {}
    for row in rows:
        cells.setdefault((row["algo"], row["net_arch"], row["contender"], int(row["seeds"])), []).append(row)
    table = []
    for (algo, net, contender, seeds), group in cells.items():
        rates = sorted(float(row["agent_steps_per_s"]) for row in group)
        ratios = sorted(float(row["ratio_to_sb3"]) for row in group)
        label = "one model" if contender == "sb3" else f"MultiSeed, S = {seeds}"
        ratio = "1" if contender == "sb3" else f"{statistics.median(ratios):.2f} [{ratios[0]:.2f}, {ratios[-1]:.2f}]"
        memory = float(group[0]["params_optim_bytes_per_agent"]) / 1024
        table.append(
            [
                MULTISEED_ALGOS.get(algo, algo),
                f"[{net.replace(',', ', ')}]",
                label,
                fmt(statistics.median(rates)),
                ratio,
                fmt(memory, 1),
                fmt(float(group[0]["replay_bytes_per_agent"]) / 2**20, 1),
            ]
        )
    return table


def multiseed() -> str:
    """MultiSeed's throughput against one model, and the learning comparison (benchmarks/multiseed_*.py)."""
    folder = RESULTS / "multiseed"
    # the main run, and runs of further algorithms in sub-folders (python benchmarks/multiseed_throughput.py
    # --algos robust_dqn --out benchmarks/results/multiseed/robust_dqn)
    throughput = [folder / "throughput.csv", *sorted(folder.glob("*/throughput.csv"))]
    learning = folder / "learning.txt"
    header = ["algorithm", "networks", "run", "agent-steps/s", "× one model: median [min, max]"]
    header += ["networks + Adam, KiB per agent", "replay buffer, MiB per agent"]
    versions = [line for line in (folder / "table.txt").read_text().splitlines() if line.startswith(("torch", "CPU"))]
    return "\n\n".join(
        [
            "### Throughput",
            "Agent-steps per second (S agents × steps / seconds), each round timing one model of the algorithm and "
            "then MultiSeed at every S, one torch thread, batch 128, one gradient step per env step, after the "
            "warm-up; the ratio is against the one model's rate in the same round. DDPG, TD3 and ActionRobustDDPG "
            "on InvertedDoublePendulum-v5, DQN on CartPole-v1. The figures vary by 10-20 % between runs on a shared "
            "machine; the ratios less.",
            md_table(header, _throughput_rows(throughput)),
            source_block(
                [
                    "python benchmarks/multiseed_throughput.py --algos ddpg td3 ar_ddpg dqn",
                    "python benchmarks/multiseed_throughput.py --algos robust_dqn \\\n"
                    "    --out benchmarks/results/multiseed/robust_dqn",
                ],
                throughput,
                versions,
            ),
            "### Same learning",
            "DDPG on Pendulum-v1, seeds 0-4, in one MultiSeed and as five separate runs (the recipe is in the "
            "script); each final policy scored by its mean return over 20 evaluation episodes on seeds 10 000-10 019.",
            "```text\n" + learning.read_text().strip() + "\n```",
            source_block(["python benchmarks/multiseed_learning.py"], [folder / "learning.csv", learning]),
        ]
    )


PAGES = {
    "ar_ddpg": ar_ddpg,
    "gamid_td3": gamid_td3,
    "aeap": aeap,
    "cvar_reinforce": cvar_reinforce,
    "robust_dqn": robust_dqn,
    "evaluation": evaluation,
    "multiseed": multiseed,
    "double_integrator": double_integrator,
}
HEADER = "<!-- Generated by docs/results_tables.py from benchmarks/results/: do not edit. -->\n\n"


#: Report figures the pages show, copied from their study's newest report: the guide "Run a benchmark" and the
#: ActionRobustDDPG page show the mass curves of the robustness study, the latter also Hopper's and Walker2d's
FIGURES = {
    "benchmark_example.png": ("ar_ddpg_robustness", "InvertedDoublePendulum-v5/mass/benchmark_parameter_curves.png"),
    "ar_ddpg_robustness_mass.png": ("ar_ddpg_robustness", "InvertedDoublePendulum-v5/mass/benchmark_parameter_curves.png"),
    "ar_ddpg_hopper_mass.png": ("ar_ddpg_hopper", "Hopper-v5/main/benchmark_parameter_curves.png"),
    "ar_ddpg_walker2d_mass.png": ("ar_ddpg_hopper", "Walker2d-v5/main/benchmark_parameter_curves.png"),
    "robust_dqn_world_success.png": (WORLD, "sb3_robust-RandomBarrier-v0/main/benchmark_success_curves.png"),
    "ensembles_half_cheetah_compute.png": ("ensembles_half_cheetah_200k", "HalfCheetah-v5/main/benchmark_compute.png"),
    "ensembles_half_cheetah_curves.png": ("ensembles_half_cheetah_200k", "HalfCheetah-v5/learning_curves.png"),
}


def copy_figures(out: Path) -> list[Path]:
    """Copy :data:`FIGURES` from their studies' newest reports into ``out`` (unchanged files are not rewritten)."""
    paths = []
    for name, (study, figure) in FIGURES.items():
        found = benchmark_summary(study)
        if found is None:
            raise FileNotFoundError(f"no report of {study!r}: the figure {name} comes from it")
        target = out / name
        data = (found[0] / figure).read_bytes()
        if not target.exists() or target.read_bytes() != data:
            target.write_bytes(data)
        paths.append(target)
    return paths


def write_all(out: Path = OUT) -> list[Path]:
    """Write ``<out>/<algo>.md`` for every algorithm page; files whose text is unchanged are not rewritten.

    :param out: the folder to write to
    :return: the paths written or already up to date
    """
    out.mkdir(parents=True, exist_ok=True)
    paths = copy_figures(out)
    for name, build in PAGES.items():
        text = HEADER + build() + "\n"
        path = out / f"{name}.md"
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
        paths.append(path)
    return paths


if __name__ == "__main__":
    for written in write_all():
        print(written.relative_to(ROOT))
