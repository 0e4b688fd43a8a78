from sb3_robust.ar_ddpg.ar_ddpg import ActionRobustDDPG
from sb3_robust.ar_ddpg.policies import ActionRobustPolicy, CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["ActionRobustDDPG", "ActionRobustPolicy", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
