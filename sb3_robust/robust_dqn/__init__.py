from sb3_robust.robust_dqn.buffers import WorstFractionReplayBuffer
from sb3_robust.robust_dqn.policies import CnnPolicy, MlpPolicy, MultiInputPolicy, RobustDQNPolicy
from sb3_robust.robust_dqn.robust_dqn import RobustDQN, adversary_reward

__all__ = [
    "CnnPolicy",
    "MlpPolicy",
    "MultiInputPolicy",
    "RobustDQN",
    "RobustDQNPolicy",
    "WorstFractionReplayBuffer",
    "adversary_reward",
]
