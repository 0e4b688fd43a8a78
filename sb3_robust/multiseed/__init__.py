"""Many seeds in one process: S independent agents trained on stacked networks (:class:`MultiSeed`)."""

from sb3_robust.multiseed.multiseed import MultiSeed

__all__ = ["MultiSeed"]
