"""Running, recording and plotting episodes: the ``zcbf-gym run`` machinery."""

from zcbf_gym.evaluation.episode import EpisodeRecord, run_episode
from zcbf_gym.evaluation.policies import POLICIES, GoToGoalPolicy, make_policy, register_policy

__all__ = [
    "POLICIES",
    "EpisodeRecord",
    "GoToGoalPolicy",
    "make_policy",
    "register_policy",
    "run_episode",
]
