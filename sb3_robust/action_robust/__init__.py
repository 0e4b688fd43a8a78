from sb3_robust.action_robust.action_robust import ActionRobustDDPG
from sb3_robust.action_robust.policies import ActionRobustPolicy, CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["ActionRobustDDPG", "ActionRobustPolicy", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
