"""Helpers shared by the algorithm fidelity tests: fixed replay batches and state_dict comparisons."""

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
        th.testing.assert_close(a[key], b[key], rtol=0, atol=atol, msg=lambda m, key=key: f"{key}: {m}")
