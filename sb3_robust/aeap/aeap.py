import math
from typing import Any, ClassVar, NamedTuple

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.type_aliases import GymEnv, PyTorchObs, Schedule

from sb3_robust.aeap.policies import AEAPPolicy, CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_robust.aeap.pruning import PruningDecision, prune_members
from sb3_robust.common.checks import check_choice, check_float, check_int, check_probability
from sb3_robust.common.ensemble import ensemble_q_values, select_members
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
#: which every pair of members lies (a larger c prunes the same members, and 1e308 would make ζ infinite)
DISTANCE_COEF_MAX = 2.0
RESAMPLE_MODES = ("episode", "step")


class AEAP(EnsembleTD3):
    """
    Adaptive Ensemble of Actors with Pruning (AEAP), on TD3: N deterministic actors and one twin critic, with
    dual-randomised actor selection and performance/redundancy pruning of the active set A.

    Paper: "Adaptive Ensemble of Actors with Pruning" (Sharon, Dey, Zhang), TMLR 2025

    Original implementation: not published (the critic target follows the authors' sibling code, see the docs)

    Behaviour: one member i ~ U(A) acts in each env, drawn again at each episode (``resample_actor``), plus the
    exploration noise. Learning: at each delayed policy update an independent j ~ U(A) is the only actor updated
    (−Q_1(s, μ_j(s))). Critic target: TD3's, through the target member chosen by ``target_actor``. Every
    ``prune_interval`` steps, on a replay batch, members whose mean Q falls below ξ of the best are pruned
    (sign-safe form), then members within ζ = c·√dim(A) (SB3's actions are in [-1, 1], so a_max = 1) of a better
    one everywhere on the batch. Evaluation (``deterministic=True``) plays the greedy member,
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
    :param performance_threshold: ξ ∈ [0, 1]: a member is pruned when its mean Q falls below ξ of the best
    :param distance_coef: c ∈ [0, 2], the redundancy threshold ζ = c·√dim(A) (c = 2: the action box's diagonal);
        None takes the preset's
    :param prune_interval: κ ≥ 1: pruning runs when the step count reaches a multiple of κ (and some gradient step
        has been made)
    :param prune_batch_size: the number of replay states the pruning statistics are computed on, at most
        ``buffer_size`` (None: ``batch_size``)
    :param target_actor: which target member acts in s′ in the critic target: ``"random"`` (one active member drawn
        per gradient step, the default), ``"max"`` (argmax_{i ∈ A} min_k Q′_k(s′, μ′_i(s′)) per state) or
        ``"acting"`` (the member acting in the first env)
    :param resample_actor: when each env's acting member is drawn again: ``"episode"`` or ``"step"``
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
    own_arguments: ClassVar[tuple[str, ...]] = (
        "preset",
        "pruning",
        "performance_threshold",
        "distance_coef",
        "prune_interval",
        "prune_batch_size",
        "target_actor",
        "resample_actor",
    )
    policy: AEAPPolicy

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
        arguments = locals()
        # Plain-Python state lives here (not in _setup_model) so that load() keeps it
        self._acting_members: np.ndarray | None = None  # the member acting in each env, (n_envs,)
        self._next_prune = 0  # the step count at which pruning runs next (set in _setup_model)
        self._updated_member: int | None = None  # the member updated by the last actor step
        #: one record per pruning round: step count, members kept and pruned, Q̄ and the reference
        self.pruning_history: list[dict[str, Any]] = []
        # The preset and c that the model's coefficients stand for (set by _setup_model, saved): load() compares a
        # preset override with them. None: not set up yet (or a file saved before they were recorded)
        self._preset_applied: str | None = None
        self._distance_coef_applied: float | None = None
        # The preset's N unless n_actors or policy_kwargs sets it (a bad preset is reported by the checks)
        default_n_actors = PRESETS[preset].n_actors if isinstance(preset, str) and preset in PRESETS else None
        self._init_ensemble(arguments, default_n_actors, _init_setup_model)

    def _setup_model(self) -> None:
        self._apply_preset_override()
        super()._setup_model()
        self._preset_applied, self._distance_coef_applied = self.preset, self.distance_coef
        # The next multiple of κ after the step count (after load() too: a prune_interval override takes effect)
        self._next_prune = (self.num_timesteps // self.prune_interval + 1) * self.prune_interval

    def _apply_preset_override(self) -> None:
        """
        After ``load(path, preset=...)``: c becomes the new preset's (unless ``distance_coef`` was given too); a
        preset whose N is not the model's is refused, since the networks fix N.

        :raises ValueError: for a preset that stands for another N
        """
        saved = self._preset_applied
        if saved is None:
            return  # a model being built (its preset is applied by __init__), or a file without the record
        preset = check_choice("preset", self.preset, PRESETS)
        if preset == saved:
            return
        coefficients = PRESETS[preset]
        n_actors = self.policy_kwargs.get("n_actors", 1)  # the saved networks' N (load() refuses policy_kwargs)
        if coefficients.n_actors != n_actors:
            raise ValueError(
                f"preset={preset!r} stands for n_actors={coefficients.n_actors} and "
                f"distance_coef={coefficients.distance_coef}, but this model was trained with {n_actors} "
                f"actors and N cannot change once the networks exist: keep preset={saved!r} and give "
                f"distance_coef={coefficients.distance_coef} to change c"
            )
        if self.distance_coef == self._distance_coef_applied:  # not given in the same load()
            self.distance_coef = coefficients.distance_coef

    @classmethod
    def _check_own_arguments(cls, args: dict[str, Any]) -> dict[str, Any]:
        preset = check_choice("preset", args["preset"], PRESETS)
        distance_coef = PRESETS[preset].distance_coef if args["distance_coef"] is None else args["distance_coef"]
        prune_batch_size = args["prune_batch_size"]
        if prune_batch_size is not None:
            # at most the buffer's capacity (the sample is drawn with replacement: more states add nothing)
            prune_batch_size = check_int("prune_batch_size", prune_batch_size, 1, int(args["buffer_size"]))
        return dict(
            preset=preset,
            pruning=check_choice("pruning", args["pruning"], PRUNING_MODES),
            performance_threshold=check_probability("performance_threshold", args["performance_threshold"]),
            distance_coef=check_float("distance_coef", distance_coef, 0.0, DISTANCE_COEF_MAX),
            prune_interval=check_int("prune_interval", args["prune_interval"], 1),
            prune_batch_size=prune_batch_size,
            target_actor=check_choice("target_actor", args["target_actor"], TARGET_ACTORS),
            resample_actor=check_choice("resample_actor", args["resample_actor"], RESAMPLE_MODES),
        )

    @property
    def n_active(self) -> int:
        """The number of active members (the size of the active set A)."""
        return int(self.actor.active.sum())

    @property
    def distance_threshold(self) -> float:
        """ζ = c·√dim(A)·a_max, with a_max = 1 in SB3's rescaled action space."""
        return self.distance_coef * math.sqrt(get_action_dim(self.action_space))

    # ------------------------------------------------------------------ behaviour: i ~ U(A) per env and episode
    def _sample_action(
        self,
        learning_starts: int,
        action_noise: ActionNoise | None = None,
        n_envs: int = 1,
    ) -> tuple[np.ndarray, np.ndarray]:
        # Only tells the policy which member acts in each env, then OffPolicyAlgorithm._sample_action (SB3 2.x)
        # predicts with deterministic=False, which EnsembleTD3Policy._predict answers with those members.
        if self._acting_members is None or len(self._acting_members) != n_envs:
            self._acting_members = self._draw_members(n_envs)
        self.policy.acting_members = th.as_tensor(self._acting_members, device=self.device)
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
        if self._acting_members is None:
            return
        redraw = np.ones(len(dones), dtype=bool) if self.resample_actor == "step" else np.asarray(dones, dtype=bool)
        if redraw.any():
            self._acting_members[redraw] = self._draw_members(int(redraw.sum()))

    # ------------------------------------------------------------------ learning: j ~ U(A), independent of i
    def _target_actions(self, next_observations: PyTorchObs) -> th.Tensor:
        if self.target_actor == "max":
            # argmax_{i ∈ A} min_k Q′_k(s′, μ′_i(s′)), state by state
            next_actions = self.actor_target(next_observations)  # (B, N, action_dim)
            values = self.policy.member_values(next_observations, next_actions, critic=self.critic_target)  # (B, N)
            return select_members(next_actions, values.argmax(dim=1))
        if self.target_actor == "acting" and self._acting_members is not None:
            member = int(self._acting_members[0])
        else:
            member = int(self._draw_members(1)[0])  # "random": one active target member for the whole batch
        return self.actor_target.forward_member(next_observations, member)  # μ′_member(s′), (B, action_dim)

    def _actor_loss(self, observations: PyTorchObs) -> th.Tensor:
        # Only μ_j learns: the others get no gradient (None), so Adam leaves their weights and state untouched
        member = self._updated_member = int(self._draw_members(1)[0])
        return -self.critic.q1_forward(observations, self.actor.forward_member(observations, member)).mean()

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
        Run one pruning round on the states given and switch the pruned members off (``policy.actor.active``).

        Non-finite states, or non-finite actions or Q values of active members (diverged networks), are an error:
        a NaN Q̄ compares false with every threshold, so a round on them would keep every member and record a NaN
        reference.

        :param observations: a batch of states (preprocessed), e.g. a replay sample
        :return: the decision
        :raises ValueError: for non-finite states, actions or Q values (nothing is pruned, nothing recorded)
        """
        _check_finite_observations(observations)
        performance, redundancy = PRUNING_MODES[self.pruning]
        self.policy.set_training_mode(False)
        with th.no_grad():
            actions = self.actor(observations)  # μ_i(s), (B, N, action_dim)
            q_values = ensemble_q_values(self.critic, observations, actions).min(dim=2).values  # (B, N)
            decision = prune_members(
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
        if self._acting_members is not None:
            # An env whose acting member was pruned gets a surviving one
            pruned = ~decision.active.cpu().numpy()[self._acting_members]
            if pruned.any():
                self._acting_members[pruned] = self._draw_members(int(pruned.sum()))
        return decision


def _check_finite_observations(observations: PyTorchObs) -> None:
    """
    Refuse states with a NaN or infinite entry.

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


__all__ = ["AEAP", "DISTANCE_COEF_MAX", "PRESETS", "Preset"]
