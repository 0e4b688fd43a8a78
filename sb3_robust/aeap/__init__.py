from sb3_robust.aeap.aeap import AEAP
from sb3_robust.aeap.policies import AEAPPolicy, CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["AEAP", "AEAPPolicy", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
