"""The compared methods of the paper (Table II/III) as named, buildable evaluation methods.

Each method wraps a fresh navigation env with its safety layer and names the nominal
policy that drives it:

==============  =====================================================================
``mpc-base``    MPC-Base: D-CBF MPC (the filter's ``mpc-all``) fed the TRUE obstacles and
                walls (:mod:`~zcbf_gym.evaluation.baselines.ground_truth`), one slot each.
``mpc-all``     MPC-All (Jian et al., ICRA 2023): LiDAR ellipses + Kalman prediction, a
                D-CBF row for every perceived ellipse (slots: obstacles + ``WALL_SLOTS``;
                beyond that the farthest are left out) at every horizon step.
``nmpc-cbf``    NMPC-CBF (Keyumarsi et al., RA-L 2023): NMPC on a barrier learned online
                from the scans (:mod:`zcbf_gym.control.learned_cbf`).
``mpc-zone``    MPC-Zone: the backup MPC whenever a buffer zone holds the robot.
``cbf-zone``    MPC-CBF-Zone (the paper's full method): CBF-QP in the zones, backup MPC
                when stuck.
``cbf-all``     the classic CLF/MPC + CBF-QP with every track (context).
``none``        the unfiltered nominal MPC (context: what the filters add).
==============  =====================================================================

Every registered filter method (:func:`~zcbf_gym.control.methods.filter_method_names`,
plugins included) is an evaluation method of the same name and label: the
:class:`~zcbf_gym.wrappers.SafetyFilterWrapper` with that method on the nominal MPC. Only
``mpc-all`` is built differently (more MPC slots, no nominal policy), and ``mpc-base`` and
``nmpc-cbf`` are not filter methods; these baselines shadow a filter method of their name.
:data:`METHODS` is a live, read-only mapping: the paper's methods in its order, then the
other filter methods in registration order.

The nominal policy is the goal-seeking :class:`~zcbf_gym.policies.MPCPolicy` for
the filters that blend or filter it. ``mpc-base``, ``mpc-all`` and ``nmpc-cbf`` plan toward
the goal themselves and never use the nominal input, so they get the cheap go-to-goal
policy and its time is not counted as controller time (``nominal_counts``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

import gymnasium as gym

#: Extra MPC slots of ``mpc-all`` for the wall segments the perception reports.
WALL_SLOTS = 8
#: The filter's barrier unless a job names another (``FilterConfig().distance_model``).
DEFAULT_BARRIER = "radial"


@dataclass(frozen=True)
class MethodSpec:
    """One compared method.

    Attributes:
        name: the method's id (``--methods`` value, file names).
        label: the paper's name for tables and legends.
        policy: nominal policy name (:data:`zcbf_gym.policies.POLICIES`).
        nominal_counts: the nominal policy is part of the controller (its time is added to
            the filter's optimisation time in Table II).
        wrap: ``wrap(env, n_obstacles, barrier) -> env`` adds the method's safety layer;
            ``barrier`` is the filter's ``FilterConfig.distance_model`` (a registered
            barrier name, ``"radial"`` by default).
        takes_barrier: the method's barriers are the configured ellipse barrier (every
            method but ``nmpc-cbf``, whose barrier is learned from the scans).
    """

    name: str
    label: str
    policy: str
    nominal_counts: bool
    wrap: Callable[[gym.Env, int, str], gym.Env]
    takes_barrier: bool = True


def _filter(method: str) -> Callable[[gym.Env, int, str], gym.Env]:
    def wrap(env: gym.Env, n_obstacles: int, barrier: str = DEFAULT_BARRIER) -> gym.Env:
        from zcbf_gym.control.config import FilterConfig
        from zcbf_gym.wrappers import SafetyFilterWrapper

        config = FilterConfig(distance_model=barrier)
        return SafetyFilterWrapper(env, config, method=method)

    return wrap


def _mpc_all(env: gym.Env, n_obstacles: int, barrier: str = DEFAULT_BARRIER) -> gym.Env:
    from zcbf_gym.control.config import FilterConfig
    from zcbf_gym.wrappers import SafetyFilterWrapper

    config = FilterConfig(mpc_max_obstacles=n_obstacles + WALL_SLOTS, distance_model=barrier)
    return SafetyFilterWrapper(env, config=config, method="mpc-all")


def _mpc_base(env: gym.Env, n_obstacles: int, barrier: str = DEFAULT_BARRIER) -> gym.Env:
    from zcbf_gym.control.config import FilterConfig
    from zcbf_gym.control.filter import SafetyFilter
    from zcbf_gym.evaluation.baselines.ground_truth import NUM_WALLS, GroundTruthPerception
    from zcbf_gym.wrappers import SafetyFilterWrapper

    config = FilterConfig(mpc_max_obstacles=n_obstacles + NUM_WALLS, distance_model=barrier)
    ground_truth_filter = SafetyFilter(
        env.unwrapped.robot, config, "mpc-all", perception=GroundTruthPerception(env)
    )
    return SafetyFilterWrapper(env, safety_filter=ground_truth_filter)


def _nmpc_cbf(env: gym.Env, n_obstacles: int, barrier: str = DEFAULT_BARRIER) -> gym.Env:
    from zcbf_gym.control.learned_cbf import LearnedCBFFilter
    from zcbf_gym.wrappers import SafetyFilterWrapper

    return SafetyFilterWrapper(env, safety_filter=LearnedCBFFilter(env.unwrapped.robot))


#: The methods that are not a plain filter method on the nominal MPC.
_BASELINES: dict[str, MethodSpec] = {
    spec.name: spec
    for spec in (
        MethodSpec("mpc-base", "MPC-Base", "go-to-goal", False, _mpc_base),
        MethodSpec("mpc-all", "MPC-All", "go-to-goal", False, _mpc_all),
        MethodSpec("nmpc-cbf", "NMPC-CBF", "go-to-goal", False, _nmpc_cbf, takes_barrier=False),
    )
}
#: The five methods of the paper, in its table order.
PAPER_METHODS = ("mpc-base", "mpc-all", "nmpc-cbf", "mpc-zone", "cbf-zone")


def _filter_spec(name: str) -> MethodSpec:
    from zcbf_gym.control.methods import get_filter_method

    return MethodSpec(name, get_filter_method(name).label, "mpc", True, _filter(name))


class _Methods(Mapping[str, MethodSpec]):
    """The evaluation methods, read from the filter method registry at every access."""

    def _names(self) -> list[str]:
        from zcbf_gym.control.methods import filter_method_names

        return list(dict.fromkeys([*PAPER_METHODS, *_BASELINES, *filter_method_names()]))

    def __getitem__(self, name: str) -> MethodSpec:
        if name in _BASELINES:
            return _BASELINES[name]
        if name not in self._names():
            raise KeyError(name)
        return _filter_spec(name)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self._names()


#: Every evaluation method by name (live: a filter method registered later is in it).
METHODS: Mapping[str, MethodSpec] = _Methods()


def get_method(name: str) -> MethodSpec:
    """The method called ``name``; ValueError listing the known ones otherwise."""
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; known: {', '.join(METHODS)}")
    return METHODS[name]
