from sb3_robust.gamid_td3.gamid_td3 import GamidTD3
from sb3_robust.gamid_td3.policies import CnnPolicy, GamidTD3Policy, MlpPolicy, MultiInputPolicy

__all__ = ["CnnPolicy", "GamidTD3", "GamidTD3Policy", "MlpPolicy", "MultiInputPolicy"]
