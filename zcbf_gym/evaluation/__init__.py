"""Running, recording and plotting episodes: the ``zcbf-gym run`` machinery.

The policies that drive the episodes, and their names, are :mod:`zcbf_gym.policies`.
"""

from zcbf_gym.evaluation.episode import EpisodeRecord, run_episode

__all__ = ["EpisodeRecord", "run_episode"]
