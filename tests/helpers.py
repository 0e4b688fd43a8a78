"""Helpers shared by the tests: fixed replay batches, state_dict comparisons, running the CLI (a new process or this one)."""

import contextlib
import io
import os
import subprocess
import sys
import traceback
import warnings
from pathlib import Path
from typing import Any

import torch as th
from stable_baselines3.common.buffers import ReplayBufferSamples
from stable_baselines3.common.logger import configure


def fixed_batch(seed: int = 0, batch_size: int = 32, obs_dim: int = 3, act_dim: int = 1) -> ReplayBufferSamples:
    """A fixed replay batch whose next states differ from its states, with some terminal transitions."""
    gen = th.Generator().manual_seed(seed)
    return ReplayBufferSamples(
        observations=th.randn(batch_size, obs_dim, generator=gen),
        actions=th.rand(batch_size, act_dim, generator=gen) * 2 - 1,
        next_observations=th.randn(batch_size, obs_dim, generator=gen) * 3,
        dones=(th.rand(batch_size, 1, generator=gen) < 0.2).float(),
        rewards=th.randn(batch_size, 1, generator=gen),
    )


def use_fixed_batch(model: Any, batch: ReplayBufferSamples) -> None:
    """Make every replay sample return ``batch`` and give the model a silent logger."""
    model.replay_buffer.sample = lambda *args, **kwargs: batch
    model.set_logger(configure(None, [""]))


def state(module: th.nn.Module) -> dict[str, th.Tensor]:
    """A detached copy of a module's state_dict."""
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def assert_states_close(a: dict[str, th.Tensor], b: dict[str, th.Tensor], atol: float = 1e-6) -> None:
    """Same keys, and every tensor within ``atol``."""
    assert a.keys() == b.keys()
    for key in a:
        th.testing.assert_close(a[key], b[key], rtol=0, atol=atol, msg=lambda m, key=key: f"{key}: {m}")  # type: ignore[misc]  # torch's stub types msg loosely


def copy_td3_weights_into_ensemble(td3: Any, ensemble_model: Any) -> None:
    """Give a one-actor ensemble model (GamidTD3, AEAP) SB3 TD3's weights: actor ``mu.`` → ``mu.0.``."""
    for name in ("actor", "actor_target"):
        weights = {k.replace("mu.", "mu.0.", 1): v for k, v in getattr(td3.policy, name).state_dict().items()}
        getattr(ensemble_model.policy, name).load_state_dict({**weights, "active": th.ones(1, dtype=th.bool)})
    for name in ("critic", "critic_target"):
        getattr(ensemble_model.policy, name).load_state_dict(getattr(td3.policy, name).state_dict())


def as_td3_actor(ensemble_state: dict[str, th.Tensor]) -> dict[str, th.Tensor]:
    """Actor 0 of an ensemble's state_dict under TD3's actor keys (``mu.0.`` → ``mu.``)."""
    return {k.replace("mu.0.", "mu.", 1): v for k, v in ensemble_state.items() if k != "active"}


def assert_same_update_as_td3(td3: Any, ensemble_model: Any, batch_size: int, steps: int = 4) -> None:
    """``steps`` train() calls of each from the same weights, batch and smoothing noise give the same networks."""
    copy_td3_weights_into_ensemble(td3, ensemble_model)
    batch = fixed_batch(batch_size=batch_size)
    use_fixed_batch(td3, batch)
    use_fixed_batch(ensemble_model, batch)
    for step in range(steps):  # critic-only and delayed actor steps (policy_delay=2)
        for model in (td3, ensemble_model):
            th.manual_seed(step)  # the same target smoothing noise
            model.train(gradient_steps=1, batch_size=batch_size)
        for name in ("critic", "critic_target"):
            assert_states_close(state(getattr(td3.policy, name)), state(getattr(ensemble_model.policy, name)))
        for name in ("actor", "actor_target"):
            assert_states_close(state(getattr(td3.policy, name)), as_td3_actor(state(getattr(ensemble_model.policy, name))))
    assert ensemble_model._n_updates == td3._n_updates == steps


#: Seconds a console-script run may take in a test.
TIMEOUT = 120


def _cli() -> list[str]:
    """The ``sb3-robust`` console script of this environment (or the module, if the script is not installed)."""
    script = Path(sys.executable).parent / "sb3-robust"
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-m", "sb3_robust.zoo.cli"]


def run_cli(args: list[str], cwd: Path, timeout: float = TIMEOUT) -> subprocess.CompletedProcess:
    """Run ``sb3-robust ARGS`` in ``cwd`` (one thread, the Agg backend) and return the finished process."""
    env = dict(os.environ, MPLBACKEND="Agg", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return subprocess.run([*_cli(), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)


def run_cli_here(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """
    Run ``sb3-robust ARGS`` in this process, in ``cwd``, and return what :func:`run_cli` would: the exit status
    (``SystemExit``'s code; 1 and the traceback on stderr for an uncaught exception, as the console script does),
    stdout, and stderr with the warnings the run issued (Python's default filters: each shown once, deprecations
    hidden). The working directory, the run options the CLI sets and torch's thread count are restored afterwards.

    For every test of a command but one end-to-end run of each (:func:`run_cli`): a new interpreter costs more than
    most of these runs.

    :param args: the arguments after ``sb3-robust``
    :param cwd: the working directory of the run
    :return: the finished run
    """
    from sb3_robust.zoo import cli, experiment

    out, err = io.StringIO(), io.StringIO()
    saved = (os.getcwd(), experiment.RUN_OPTIONS, th.get_num_threads())
    code = 0
    try:
        os.chdir(cwd)
        with warnings.catch_warnings(record=True) as issued, contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            warnings.simplefilter("default")
            for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
                warnings.simplefilter("ignore", category)
            try:
                cli.main(args)
            except SystemExit as exit_info:
                if exit_info.code is None or isinstance(exit_info.code, int):
                    code = exit_info.code or 0
                else:
                    print(exit_info.code, file=sys.stderr)
                    code = 1
            except Exception:
                traceback.print_exc()
                code = 1
    finally:
        os.chdir(saved[0])
        experiment.run_options(saved[1])
        th.set_num_threads(saved[2])
    shown = "".join(warnings.formatwarning(w.message, w.category, w.filename, w.lineno) for w in issued)
    return subprocess.CompletedProcess([*_cli(), *args], code, out.getvalue(), shown + err.getvalue())


def explain(result: subprocess.CompletedProcess) -> str:
    """A failed run's return code and the ends of its output, for an assertion message."""
    return f"returncode {result.returncode}\n--- stdout ---\n{result.stdout[-4000:]}\n--- stderr ---\n{result.stderr[-4000:]}"
