import math
from typing import Any, ClassVar, NamedTuple, cast

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.type_aliases import GymEnv, PyTorchObs, Schedule

from sb3_robust.aeap.policies import AEAPPolicy, CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_robust.aeap.pruning import PruningDecision, check_finite_observations, prune_actors
from sb3_robust.common.checks import Check, check_int, check_probability, float_in, int_at_least, one_of, optional
from sb3_robust.common.ensemble import ensemble_q_values, select_actors
from sb3_robust.common.ensemble_td3 import EnsembleTD3


class Preset(NamedTuple):
    """An AEAP configuration of the paper: the initial ensemble size N and the distance coefficient c."""

    n_actors: int
    distance_coef: float


#: The paper's two settings: conservative (stability) and aggressive (hard exploration, sparse rewards)
PRESETS = {"conservative": Preset(3, 1.0), "aggressive": Preset(7, 1.5)}
#: ``pruning``: which of the two tests run (the paper's ablation: none, +P, +R, +PR)
PRUNING_MODES = {"both": (True, True), "performance": (True, False), "redundancy": (False, True), "none": (False, False)}
TARGET_ACTORS = ("random", "max", "acting")
#: The largest ``distance_coef`` c: ζ = c·√dim(A) = 2·√dim(A) is the diagonal of SB3's [-1, 1] action box, within
#: which every pair of actors lies (a larger c prunes the same actors, and 1e308 would make ζ infinite)
DISTANCE_COEF_MAX = 2.0
RESAMPLE_MODES = ("episode", "step")


class AEAP(EnsembleTD3):
    """
    Adaptive Ensemble of Actors with Pruning (AEAP), on TD3: N deterministic actors and one twin critic, with
    dual-randomised actor selection and performance/redundancy pruning of the active set A.

    Paper: "Adaptive Ensemble of Actors with Pruning" (Sharon, Dey, Zhang), TMLR 2025

    Original implementation: not published (the critic target follows the authors' sibling code, see the docs)

    Behaviour: one actor i ~ U(A) acts in each env, drawn again at each episode (``resample_actor``), plus the
    exploration noise. Learning: at each delayed policy update an independent j ~ U(A) is the only actor updated
    (−Q_1(s, μ_j(s))). Critic target: TD3's, through the target actor chosen by ``target_actor``. Every
    ``prune_interval`` steps, on a replay batch, actors whose mean Q falls below ξ of the best are pruned
    (sign-safe form), then actors within ζ = c·√dim(A) (SB3's actions are in [-1, 1], so a_max = 1) of a better
    one everywhere on the batch. Evaluation (``deterministic=True``) plays the greedy actor,
    argmax_{i ∈ A} min_k Q_k(s, μ_i(s)). With N = 1 and ``pruning="none"`` it is exactly TD3.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, MultiInputPolicy)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: learning rate for adam optimizer,
        the same learning rate will be used for all networks (Q-Values and Actor networks)
        it can be a function of the current progress remaining (from 1 to 0)
    :param buffer_size: size of the replay buffer
    :param learning_starts: how many steps of the model to collect transitions for before learning starts
    :param batch_size: Minibatch size for each gradient update
    :param tau: the soft update coefficient ("Polyak update", between 0 and 1)
    :param gamma: the discount factor
    :param train_freq: Update the model every ``train_freq`` steps. Alternatively pass a tuple of frequency and unit
        like ``(5, "step")`` or ``(2, "episode")``.
    :param gradient_steps: How many gradient steps to do after each rollout (see ``train_freq``)
        Set to ``-1`` means to do as many gradient steps as steps done in the environment
        during the rollout.
    :param action_noise: the action noise type (None by default), this can help
        for hard exploration problem. Cf common.noise for the different action noise type.
    :param replay_buffer_class: Replay buffer class to use (for instance ``HerReplayBuffer``).
        If ``None``, it will be automatically selected.
    :param replay_buffer_kwargs: Keyword arguments to pass to the replay buffer on creation.
    :param optimize_memory_usage: Enable a memory efficient variant of the replay buffer
        at a cost of more complexity.
    :param n_steps: When n_step > 1, uses n-step return (with the NStepReplayBuffer) when updating the Q-value network.
    :param policy_delay: Policy and target networks will only be updated once every policy_delay steps
        per training steps. The Q values will be updated policy_delay more often (update every training step).
    :param target_policy_noise: Standard deviation of Gaussian noise added to target policy
        (smoothing noise)
    :param target_noise_clip: Limit for absolute value of target policy smoothing noise.
    :param n_actors: N, the initial number of actors (the policy argument ``n_actors``; None: ``policy_kwargs``'s,
        else the preset's)
    :param preset: ``"conservative"`` (N = 3, c = 1.0) or ``"aggressive"`` (N = 7, c = 1.5, for sparse rewards);
        it fills in ``n_actors`` and ``distance_coef`` where they are not given. A ``load()`` override sets c to the
        new preset's (unless ``distance_coef`` is given too) and is refused where its N is not the model's
    :param pruning: which tests run: ``"both"`` (the paper), ``"performance"``, ``"redundancy"`` or ``"none"``
    :param performance_threshold: ξ ∈ [0, 1]: an actor is pruned when its mean Q falls below ξ of the best
    :param distance_coef: c ∈ [0, 2], the redundancy threshold ζ = c·√dim(A) (c = 2: the action box's diagonal);
        None takes the preset's
    :param prune_interval: κ ≥ 1: pruning runs when the step count reaches a multiple of κ (and some gradient step
        has been made)
    :param prune_batch_size: the number of replay states the pruning statistics are computed on, at most
        ``buffer_size`` (None: ``batch_size``)
    :param target_actor: which target actor acts in s′ in the critic target: ``"random"`` (one active actor drawn
        per gradient step, the default), ``"max"`` (argmax_{i ∈ A} min_k Q′_k(s′, μ′_i(s′)) per state) or
        ``"acting"`` (the actor acting in the first env)
    :param resample_actor: when each env's acting actor is drawn again: ``"episode"`` or ``"step"``
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation (``n_actors``: N)
    :param verbose: Verbosity level: 0 for no output, 1 for info messages (such as device or wrappers used and the
        pruning decisions), 2 for debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
        Setting it to auto, the code will be run on the GPU if possible.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    policy: AEAPPolicy
    #: checked in ``__init__`` and again after ``load()`` (``distance_coef=None`` takes the preset's c,
    #: ``prune_batch_size`` is checked against ``buffer_size`` in :meth:`_check_hyperparameter_relations`)
    hyperparameter_checks: ClassVar[dict[str, Check]] = {
        **EnsembleTD3.hyperparameter_checks,
        "preset": one_of(*PRESETS),
        "pruning": one_of(*PRUNING_MODES),
        "performance_threshold": check_probability,
        "distance_coef": optional(float_in(0.0, DISTANCE_COEF_MAX)),
        "prune_interval": int_at_least(1),
        "target_actor": one_of(*TARGET_ACTORS),
        "resample_actor": one_of(*RESAMPLE_MODES),
    }
    renamed_attributes: ClassVar[dict[str, str]] = {
        **EnsembleTD3.renamed_attributes,
        "_acting_members": "_acting_actors",
        "_updated_member": "_updated_actor",
    }

    def __init__(
        self,
        policy: str | type[AEAPPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        policy_delay: int = 2,
        target_policy_noise: float = 0.2,
        target_noise_clip: float = 0.5,
        n_actors: int | None = None,
        preset: str = "conservative",
        pruning: str = "both",
        performance_threshold: float = 0.85,
        distance_coef: float | None = None,
        prune_interval: int = 10_000,
        prune_batch_size: int | None = None,
        target_actor: str = "random",
        resample_actor: str = "episode",
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ):
        super().__init__(
            policy=policy,
            env=env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            policy_delay=policy_delay,
            target_policy_noise=target_policy_noise,
            target_noise_clip=target_noise_clip,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        self.n_actors = n_actors
        self.preset = preset
        self.pruning = pruning
        self.performance_threshold = performance_threshold
        self.distance_coef = distance_coef
        self.prune_interval = prune_interval
        self.prune_batch_size = prune_batch_size
        self.target_actor = target_actor
        self.resample_actor = resample_actor
        # The preset and c that the model's coefficients stand for (set by _setup_model, saved): load() compares a
        # preset override with them. None: not set up yet (or a file saved before they were recorded)
        self._preset_applied: str | None = None
        self._distance_coef_applied: float | None = None
        # User errors before any network is built (and again in _setup_model, after load())
        self._check_hyperparameters()
        # Whether SB3 picks the replay buffer (from n_steps): it is picked again after load() (see _setup_model)
        self._auto_replay_buffer = replay_buffer_class is None
        # Plain-Python state lives here (not in _setup_model) so that load() keeps it
        self._acting_actors: np.ndarray | None = None  # the actor acting in each env, (n_envs,)
        self._next_prune = 0  # the step count at which pruning runs next (set in _setup_model)
        self._updated_actor: int | None = None  # the actor updated by the last actor step
        #: one record per pruning round: step count, actors kept and pruned, Q̄ and the reference
        self.pruning_history: list[dict[str, Any]] = []
        if _init_setup_model:
            self._setup_model()

    def _default_n_actors(self) -> int:
        return PRESETS[self.preset].n_actors

    def _check_hyperparameter_relations(self) -> None:
        super()._check_hyperparameter_relations()
        if self._preset_applied is not None and self.preset != self._preset_applied:
            # load(path, preset=...): c becomes the new preset's (unless distance_coef was given too); a preset
            # whose N is not the model's is refused, since the networks fix N
            coefficients = PRESETS[self.preset]
            if coefficients.n_actors != self.n_actors:
                raise ValueError(
                    f"preset={self.preset!r} stands for n_actors={coefficients.n_actors} and "
                    f"distance_coef={coefficients.distance_coef}, but this model was trained with {self.n_actors} "
                    f"actors and N cannot change once the networks exist: keep preset={self._preset_applied!r} and "
                    f"give distance_coef={coefficients.distance_coef} to change c"
                )
            if self.distance_coef == self._distance_coef_applied:  # not given in the same load()
                self.distance_coef = coefficients.distance_coef
        if self.distance_coef is None:
            self.distance_coef = PRESETS[self.preset].distance_coef
        if self.prune_batch_size is not None:
            # at most the buffer's capacity (the sample is drawn with replacement: more states add nothing)
            self.prune_batch_size = check_int("prune_batch_size", self.prune_batch_size, 1, self.buffer_size)

    def _setup_model(self) -> None:
        super()._setup_model()
        self._preset_applied, self._distance_coef_applied = self.preset, self.distance_coef
        # The next multiple of κ after the step count (after load() too: a prune_interval override takes effect)
        self._next_prune = (self.num_timesteps // self.prune_interval + 1) * self.prune_interval

    @property
    def n_active(self) -> int:
        """The number of active actors (the size of the active set A)."""
        return int(self.actor.active.sum())

    @property
    def distance_threshold(self) -> float:
        """ζ = c·√dim(A)·a_max, with a_max = 1 in SB3's rescaled action space."""
        # distance_coef is a float once checked (None takes the preset's c)
        return cast(float, self.distance_coef) * math.sqrt(get_action_dim(self.action_space))

    # ------------------------------------------------------------------ behaviour: i ~ U(A) per env and episode
    def _sample_action(
        self,
        learning_starts: int,
        action_noise: ActionNoise | None = None,
        n_envs: int = 1,
    ) -> tuple[np.ndarray, np.ndarray]:
        # Only tells the policy which actor acts in each env, then OffPolicyAlgorithm._sample_action (SB3 2.x)
        # predicts with deterministic=False, which EnsembleTD3Policy._predict answers with those actors.
        if self._acting_actors is None or len(self._acting_actors) != n_envs:
            self._acting_actors = self._draw_actors(n_envs)
        self.policy.acting_actors = th.as_tensor(self._acting_actors, device=self.device)
        return super()._sample_action(learning_starts, action_noise, n_envs)

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        # The hook of OffPolicyAlgorithm.collect_rollouts (SB3 2.x) that sees each step's dones
        if self._acting_actors is None:
            return
        redraw = np.ones(len(dones), dtype=bool) if self.resample_actor == "step" else np.asarray(dones, dtype=bool)
        if redraw.any():
            self._acting_actors[redraw] = self._draw_actors(int(redraw.sum()))

    # ------------------------------------------------------------------ learning: j ~ U(A), independent of i
    def _target_actions(self, next_observations: PyTorchObs) -> th.Tensor:
        if self.target_actor == "max":
            # argmax_{i ∈ A} min_k Q′_k(s′, μ′_i(s′)), state by state
            next_actions = self.actor_target(next_observations)  # (B, N, action_dim)
            values = self.policy.actor_values(next_observations, next_actions, critic=self.critic_target)  # (B, N)
            return select_actors(next_actions, values.argmax(dim=1))
        if self.target_actor == "acting" and self._acting_actors is not None:
            index = int(self._acting_actors[0])
        else:
            index = int(self._draw_actors(1)[0])  # "random": one active target actor for the whole batch
        return self.actor_target.forward_actor(next_observations, index)  # μ′_index(s′), (B, action_dim)

    def _actor_loss(self, observations: PyTorchObs) -> th.Tensor:
        # Only μ_j learns: the others get no gradient (None), so Adam leaves their weights and state untouched
        j = self._updated_actor = int(self._draw_actors(1)[0])
        # SB3 annotates q1_forward's obs as a Tensor, but it passes it to extract_features, which takes dicts too
        return -self.critic.q1_forward(observations, self.actor.forward_actor(observations, j)).mean()  # type: ignore[arg-type]

    def _record_train_stats(self) -> None:
        self.logger.record("train/n_actors", self.n_active)

    # ------------------------------------------------------------------ pruning every κ steps
    def _on_step(self) -> None:
        # OffPolicyAlgorithm.collect_rollouts (SB3 2.x) calls it after every env step (num_timesteps is updated)
        super()._on_step()
        if self.pruning == "none" or self.num_timesteps < self._next_prune:
            return
        self._next_prune = (self.num_timesteps // self.prune_interval + 1) * self.prune_interval
        batch_size = self.batch_size if self.prune_batch_size is None else self.prune_batch_size
        if self._n_updates == 0 or self.replay_buffer is None or self.replay_buffer.size() == 0:
            return  # nothing learnt yet: the critic's values would be noise
        self.prune(self.replay_buffer.sample(batch_size, env=self._vec_normalize_env).observations)

    def prune(self, observations: PyTorchObs) -> PruningDecision:
        """
        Run one pruning round on the states given and switch the pruned actors off (``policy.actor.active``).

        Non-finite states, or non-finite actions or Q values of active actors (diverged networks), are an error:
        a NaN Q̄ compares false with every threshold, so a round on them would keep every actor and record a NaN
        reference.

        :param observations: a batch of states (preprocessed), e.g. a replay sample
        :return: the decision
        :raises ValueError: for non-finite states, actions or Q values (nothing is pruned, nothing recorded)
        """
        check_finite_observations(observations)
        performance, redundancy = PRUNING_MODES[self.pruning]
        self.policy.set_training_mode(False)
        with th.no_grad():
            actions = self.actor(observations)  # μ_i(s), (B, N, action_dim)
            q_values = ensemble_q_values(self.critic, observations, actions).min(dim=2).values  # (B, N)
            decision = prune_actors(
                q_values,
                actions,
                self.actor.active,
                self.performance_threshold,
                self.distance_threshold,
                performance=performance,
                redundancy=redundancy,
            )
            self.actor.active.copy_(decision.active)
            self.actor_target.active.copy_(decision.active)
        record = dict(
            timestep=self.num_timesteps,
            active=decision.active.nonzero().flatten().tolist(),
            performance=decision.performance,
            redundancy=[list(pair) for pair in decision.redundancy],  # lists: the record is saved as JSON
            values=decision.values,
            reference=decision.reference,
        )
        self.pruning_history.append(record)
        if self.verbose >= 1 and (decision.performance or decision.redundancy):
            print(
                f"AEAP step {self.num_timesteps}: pruned {record['performance']} (performance), "
                f"{[pair[0] for pair in decision.redundancy]} (redundancy); active {record['active']}"
            )
        if self._acting_actors is not None:
            # An env whose acting actor was pruned gets a surviving one
            pruned = ~decision.active.cpu().numpy()[self._acting_actors]
            if pruned.any():
                self._acting_actors[pruned] = self._draw_actors(int(pruned.sum()))
        return decision


__all__ = ["AEAP", "DISTANCE_COEF_MAX", "PRESETS", "Preset"]
