"""Gymnasium wrappers around the zcbf_gym environments."""

from zcbf_gym.wrappers.safety_filter import FILTER_INFO_KEYS, SafetyFilterWrapper

__all__ = ["FILTER_INFO_KEYS", "SafetyFilterWrapper"]
