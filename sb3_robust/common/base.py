"""
What every sb3_robust algorithm adds to its SB3 base, in one place: atomic saves, the table of hyperparameter
checks (run in ``__init__`` and again after ``load()``), the divergence guard, the action-space check, and the
algorithm's own random streams (seeded with SB3's, kept across ``load()``).

An algorithm file then holds its constructor (plain ``self.x = x`` attributes), its check table and its update::

    class MyAlgorithm(RobustOffPolicyMixin, TD3):
        hyperparameter_checks = {**OFF_POLICY_CHECKS, "alpha": check_probability}
        random_streams = ("_coin_rng",)
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from sb3_robust.common.callbacks import DivergenceGuardMixin
from sb3_robust.common.checks import CheckedHyperparametersMixin, SpaceCheckMixin, WarmUpWarningMixin
from sb3_robust.common.files import AtomicReplayBufferMixin, AtomicSaveMixin


class RobustAlgorithmMixin(AtomicSaveMixin, CheckedHyperparametersMixin, DivergenceGuardMixin, SpaceCheckMixin):
    """
    Mixin for sb3_robust's algorithms (on- and off-policy), placed before the SB3 base class.

    Besides its bases' jobs it keeps the algorithm's own numpy generators (:attr:`random_streams`, e.g. the PR-MDP
    coin flips) apart from SB3's, so that the streams SB3 draws from stay the base algorithm's: each is seeded from
    ``seed`` when the model is built and by ``set_random_seed(seed)``, and ``load()`` keeps the saved stream
    (SB3's ``_setup_model`` calls ``set_random_seed(self.seed)``, on ``load()`` too, which would restart it; a
    ``seed`` override of ``load()`` reseeds it, as it reseeds SB3's).
    ``tests/test_algorithms.py::test_save_load`` fails if a saved stream is lost.
    """

    #: names of the algorithm's own ``np.random.Generator`` attributes
    random_streams: ClassVar[tuple[str, ...]] = ()

    def _seed_random_streams(self, seed: int | None) -> None:
        for name in self.random_streams:
            setattr(self, name, np.random.default_rng(seed))

    def _setup_model(self) -> None:
        streams = {name: getattr(self, name, None) for name in self.random_streams}
        super()._setup_model()  # type: ignore[misc]
        for name, stream in streams.items():
            setattr(self, name, np.random.default_rng(self.seed) if stream is None else stream)  # type: ignore[attr-defined]

    def set_random_seed(self, seed: int | None = None) -> None:
        """
        Set the seed of the pseudo-random generators (python, numpy, pytorch, gym, action space) and of the
        algorithm's own streams.

        :param seed: the seed
        """
        super().set_random_seed(seed)  # type: ignore[misc]
        if seed is not None:
            self._seed_random_streams(seed)

    @classmethod
    def load(
        cls,
        path: Any,
        env: Any = None,
        device: Any = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> Any:
        """
        Load the model from a zip file (SB3's ``load``, after the checks of the overrides and of the file); a
        ``seed`` override reseeds the algorithm's own streams too (without it they continue the saved streams).

        :param path: path to the file (or a file-like) where to load the agent from
        :param env: the new environment to run the loaded model on (can be None if you only need prediction
            from a trained model); it has priority over any saved environment
        :param device: device on which the code should run
        :param custom_objects: dictionary of objects to replace upon loading, as in SB3
        :param print_system_info: whether to print the system info of the saved model and of this machine
        :param force_reset: force a ``reset()`` before training (as in SB3)
        :param kwargs: constructor arguments that change the model (each takes effect or is refused)
        :return: new model instance with loaded parameters
        :raises TypeError: for an override that is not a constructor argument
        :raises ~sb3_robust.common.files.ModelFileError: (a ``ValueError``) for a file that is not a model of this
            algorithm
        """
        model = super().load(
            path,
            env=env,
            device=device,
            custom_objects=custom_objects,
            print_system_info=print_system_info,
            force_reset=force_reset,
            **kwargs,
        )
        if kwargs.get("seed") is not None:
            model._seed_random_streams(model.seed)
        return model


class RobustOffPolicyMixin(AtomicReplayBufferMixin, WarmUpWarningMixin, RobustAlgorithmMixin):
    """
    :class:`RobustAlgorithmMixin` for off-policy algorithms: atomic replay-buffer saves too, and a warning when
    ``learn()``'s budget ends before ``learning_starts``.
    """


__all__ = ["RobustAlgorithmMixin", "RobustOffPolicyMixin"]
