"""State estimation: the navsat transform and the EKF (odom -> base_link)."""

from fsai.estimation.ekf import EkfSettings, Outcome, StateEstimator, load_ekf_settings
from fsai.estimation.navsat import LocalFix, NavSatConfig, NavSatTransform

__all__ = [
    "EkfSettings", "LocalFix", "NavSatConfig", "NavSatTransform", "Outcome", "StateEstimator",
    "load_ekf_settings",
]  # fmt: skip
