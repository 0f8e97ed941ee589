"""Gymnasium wrappers around the zcbf_gym environments."""

from zcbf_gym.wrappers.safety_filter import FILTER_INFO_KEYS, SafetyFilterWrapper
from zcbf_gym.wrappers.sensor_faults import FAULT_KINDS, SensorFault, SensorFaultWrapper

__all__ = [
    "FAULT_KINDS",
    "FILTER_INFO_KEYS",
    "SafetyFilterWrapper",
    "SensorFault",
    "SensorFaultWrapper",
]
