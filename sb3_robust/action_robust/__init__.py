from sb3_robust.action_robust.action_robust import ActionRobustDDPG
from sb3_robust.action_robust.policies import ActionRobustPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["ActionRobustDDPG", "ActionRobustPolicy", "MlpPolicy", "MultiInputPolicy"]
