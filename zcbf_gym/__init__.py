"""zcbf_gym: safe navigation of LiDAR-equipped mobile robots.

``import zcbf_gym`` registers the Gymnasium environments (idempotently), so
``gym.make("zcbf_gym/Navigation-v0")`` works; ``gym.register_envs(zcbf_gym)`` does the
same and keeps linters from flagging the import as unused.
"""

from zcbf_gym.registration import register_envs

__version__ = "0.1.0"

register_envs()

__all__ = ["__version__", "register_envs"]
