"""zcbf_gym: safe navigation of LiDAR-equipped mobile robots.

``import zcbf_gym`` registers the Gymnasium environments (idempotently, see
:mod:`zcbf_gym.envs.registration`), so ``gym.make("zcbf_gym/Navigation-v0")`` works;
``gym.register_envs(zcbf_gym)`` does the same and keeps linters from flagging the import as
unused. Without gymnasium the import registers nothing and still succeeds: the perception
(:mod:`zcbf_gym.perception`), the control (:mod:`zcbf_gym.control`) and
:mod:`zcbf_gym.common` need neither gymnasium nor pymunk, so they run on a robot without
the simulator.
"""

__version__ = "0.1.0"

try:
    import gymnasium  # noqa: F401  (only to learn whether the env can be registered)
except ModuleNotFoundError as missing:
    if missing.name != "gymnasium":  # gymnasium is there but broken: say so
        raise
else:
    from zcbf_gym.envs.registration import register_envs

    register_envs()

__all__ = ["__version__"]
