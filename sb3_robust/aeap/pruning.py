"""AEAP's dual pruning rule: performance (mean Q against the best) and redundancy (action-space distance)."""

from dataclasses import dataclass, field

import torch as th
from stable_baselines3.common.type_aliases import PyTorchObs


@dataclass
class PruningDecision:
    """
    What one pruning round decided.

    :param active: the new active mask, shape (K,)
    :param values: Q̄_i = E_B[min_k Q_k(s, μ_i(s))] per actor (NaN for actors that were already inactive)
    :param reference: R = E_B[max_{j ∈ A} min_k Q_k(s, μ_j(s))], the performance test's reference
    :param performance: actors pruned by the performance test
    :param redundancy: (pruned, kept) pairs of the redundancy test: ``pruned`` lay within ζ of ``kept``
    """

    active: th.Tensor
    values: list[float]
    reference: float
    performance: list[int] = field(default_factory=list)
    redundancy: list[tuple[int, int]] = field(default_factory=list)


def prune_actors(
    q_values: th.Tensor,
    actions: th.Tensor,
    active: th.Tensor,
    performance_threshold: float,
    distance_threshold: float,
    performance: bool = True,
    redundancy: bool = True,
) -> PruningDecision:
    """
    One round of AEAP's dual pruning on a batch of B states (no gradient; the best actor is never pruned).

    1. Performance: Q̄_i = E_B[q_i(s)] with q_i(s) = min_k Q_k(s, μ_i(s)), against the paper's reference
       R = E_B[max_{j ∈ A} q_j(s)]. The paper prunes i when Q̄_i < ξ·R, which only means "below ξ of the best" for
       R > 0: for R < 0 every actor, the best included, lies below ξ·R. We use the sign-safe form
       Q̄_i < R − (1 − ξ)·abs(R) (the same test when R ≥ 0; for R < 0, more than (1 − ξ)·abs(R) below R).
    2. Redundancy, among the survivors, best first: D_ij = max_{s ∈ B} ‖μ_i(s) − μ_j(s)‖₂ < ζ ⇒ prune the one with
       the lower Q̄ (an actor is compared only with actors that are still kept).

    :param q_values: q_i(s), shape (B, K)
    :param actions: μ_i(s) in SB3's [-1, 1] units, shape (B, K, action_dim)
    :param active: the current active mask, shape (K,)
    :param performance_threshold: ξ ∈ [0, 1]
    :param distance_threshold: ζ ≥ 0, in the units of ``actions``
    :param performance: apply the performance test
    :param redundancy: apply the redundancy test
    :return: the decision (the new mask has at least one actor, and only actors of ``active``)
    :raises ValueError: if an active actor's Q values or actions are not finite (a NaN Q̄ passes every
        comparison as False: the round would keep every actor and report a NaN reference)
    """
    keep = active.clone()
    indices = th.nonzero(active, as_tuple=False).flatten()
    for name, tensor in (("q_values", q_values), ("actions", actions)):
        # (B, n_active) or (B, n_active, action_dim) → per active actor: any non-finite entry on the batch
        bad = (~th.isfinite(tensor[:, indices])).reshape(tensor.shape[0], len(indices), -1).any(dim=2).any(dim=0)
        if bad.any():
            raise ValueError(
                f"{name} must be finite for the active actors (diverged networks?), got non-finite values for "
                f"actors {indices[bad].tolist()}"
            )
    values = q_values.mean(dim=0)  # Q̄_i, (K,)
    reference = q_values[:, indices].max(dim=1).values.mean()  # R = E_B[max_{j ∈ A} q_j(s)]
    order = indices[th.argsort(values[indices], descending=True)]  # active actors, best Q̄ first (stable ties)
    best = int(order[0])
    decision = PruningDecision(
        keep, [float(v) if a else float("nan") for v, a in zip(values, active, strict=True)], float(reference)
    )
    if performance:
        floor = reference - (1.0 - performance_threshold) * reference.abs()
        for i in order[1:].tolist():
            if values[i] < floor:
                keep[i] = False
                decision.performance.append(i)
    if redundancy:
        distances = (actions.unsqueeze(2) - actions.unsqueeze(1)).norm(dim=3).max(dim=0).values  # D_ij, (K, K)
        kept = [best]
        for i in order[1:].tolist():
            if not keep[i]:
                continue
            close = [j for j in kept if distances[i, j] < distance_threshold]
            if close:
                keep[i] = False
                decision.redundancy.append((i, close[0]))
            else:
                kept.append(i)
    return decision


def check_finite_observations(observations: PyTorchObs) -> None:
    """
    Refuse states with a NaN or infinite entry (the states of a pruning round).

    :param observations: a batch of states (a tensor, or a dict of tensors)
    :raises ValueError: naming the first non-finite value (and the key, for dict observations)
    """
    items = observations.items() if isinstance(observations, dict) else [(None, observations)]
    for key, value in items:
        bad = ~th.isfinite(value.float())
        if bad.any():
            where = "observations" if key is None else f"observations[{key!r}]"
            raise ValueError(
                f"prune(): {where} must be finite, got {value[bad].flatten()[0].item()} in "
                f"{int(bad.flatten(1).any(dim=1).sum())} of {len(value)} states"
            )


__all__ = ["PruningDecision", "check_finite_observations", "prune_actors"]
