"""The TwoLinkTracking environments: the single env and its native vector version."""
from .two_link_tracking import (
    OBS_DDQD,
    OBS_DIM,
    OBS_DQ,
    OBS_DQD,
    OBS_E,
    OBS_EDOT,
    OBS_Q,
    OBS_QD,
    TwoLinkTrackingEnv,
)
from .vector import TwoLinkTrackingVectorEnv

__all__ = [
    "TwoLinkTrackingEnv", "TwoLinkTrackingVectorEnv", "OBS_Q", "OBS_DQ", "OBS_QD", "OBS_DQD",
    "OBS_DDQD", "OBS_E", "OBS_EDOT", "OBS_DIM",
]
