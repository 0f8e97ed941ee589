"""SafetyFilterWrapper: make any policy's action safe inside a zcbf_gym env."""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol, SupportsFloat, runtime_checkable

import gymnasium as gym
import numpy as np

from zcbf_gym.common.actions import validate_action
from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.control.config import FilterConfig
from zcbf_gym.control.filter import FilterDiagnostics, SafetyFilter
from zcbf_gym.control.methods import FilterMethod, as_filter_method
from zcbf_gym.wrappers.overlays import filter_overlays

#: The ``info`` keys the wrapper adds (flat, fixed shapes, so vector envs stack them).
FILTER_INFO_KEYS = (
    "filter_mode",
    "filter_n_active",
    "filter_n_tracks",
    "filter_intervened",
    "filter_action_nominal",
    "filter_action_safe",
    "filter_h_min",
    "filter_status",
    "filter_solve_time",
)


@runtime_checkable
class FilterProtocol(Protocol):
    """What the wrapper drives: :class:`SafetyFilter`, or a baseline with the same interface
    (:class:`~zcbf_gym.control.learned_cbf.LearnedCBFFilter`, NMPC-CBF).

    Attributes:
        robot: the robot it filters for (input set, radius).
        config: its parameters.
        method: its method name (``FilterDiagnostics.method``, the wrapper's ``method``).
    """

    robot: RobotSpec
    config: Any
    method: str

    def reset(self) -> None:
        """Forget everything learned or tracked in the last episode."""

    def filter(
        self,
        u_nom: np.ndarray,
        scan: LaserScan,
        pose: np.ndarray,
        time: float,
        goal: np.ndarray | None = None,
        *,
        scan_time: float | None = None,
    ) -> tuple[np.ndarray, FilterDiagnostics]:
        """The safe input ``(v, w)`` for ``u_nom`` and what the step did."""


class SafetyFilterWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Filter the policy's action with the zone-activated CBF safety filter.

    Each step the wrapper maps the policy's normalized action onto ``(v, w)``, runs the
    :class:`~zcbf_gym.control.filter.SafetyFilter` on the env's latest LiDAR scan and
    odometry pose (never the simulator's ground truth: the filter sees what a real robot
    would), and steps the env with the safe action. Scan, pose and (if any) the scan's
    stamp ``scan_time`` are read through the wrapper chain, so a wrapper below this one
    that alters them (:class:`~zcbf_gym.wrappers.sensor_faults.SensorFaultWrapper`) is
    honoured; which env of the chain answers is looked up at construction and at every
    ``reset`` (as ``get_wrapper_attr`` would find it), not walked again every step.
    Observation and action spaces are unchanged, so it drops into any training or
    evaluation loop; the tracker, stuck log and MPC warm starts are reset with the env.

    ``info`` gains flat keys (``FILTER_INFO_KEYS``): ``filter_mode`` (``"goal-seeking"``,
    ``"exploration"`` or ``"backup"``), ``filter_n_active``, ``filter_n_tracks``,
    ``filter_intervened``, ``filter_action_nominal`` and ``filter_action_safe`` (normalized
    actions, float32 ``(2,)``), ``filter_h_min`` [m] (``nan`` without tracks),
    ``filter_status`` (``"ok"`` or the fallback that acted, one of
    :data:`~zcbf_gym.control.filter_diagnostics.FILTER_STATUSES`) and ``filter_solve_time``
    [s].
    The last :class:`~zcbf_gym.control.filter.FilterDiagnostics` is kept in
    :attr:`last_diagnostics`. With a render mode set, the tracked ellipses (static green,
    dynamic red), their predictions, the buffer zones and the mode are drawn on the frames.

    Args:
        env: a zcbf_gym navigation env (possibly wrapped); its ``unwrapped`` must expose
            ``scan``, ``odometry_pose``, ``robot``, ``sim_time`` and ``current_goal``.
        config: filter parameters; ``FilterConfig()`` when ``None``.
        method: a registered filter method's name
            (:func:`~zcbf_gym.control.methods.filter_method_names`; ``"cbf-zone"`` is the
            paper's full method) or a :class:`~zcbf_gym.control.methods.FilterMethod`.
        use_goal: give the backup MPC the env's current goal (the paper's goal-seeking
            backup). ``False`` makes the backup track the policy's action instead (a purely
            predictive safety filter that needs no task knowledge).
        safety_filter: a ready filter (:class:`FilterProtocol`) to use instead of building
            one: a :class:`SafetyFilter` with an injected perception, as the ground-truth
            MPC-Base baseline does, or the learned-CBF baseline
            (:class:`~zcbf_gym.control.learned_cbf.LearnedCBFFilter`); ``config`` and
            ``method`` are then taken from it and must be left at their defaults.
    """

    def __init__(
        self,
        env: gym.Env,
        config: FilterConfig | None = None,
        method: str | FilterMethod = "cbf-zone",
        use_goal: bool = True,
        safety_filter: FilterProtocol | None = None,
    ) -> None:
        # An injected filter (solver handles, perception state) cannot be deep-copied into
        # the env spec; the spec then records only the plain arguments.
        gym.utils.RecordConstructorArgs.__init__(
            self, config=config, method=method, use_goal=use_goal
        )
        gym.Wrapper.__init__(self, env)
        base = env.unwrapped
        missing = [
            name
            for name in ("scan", "odometry_pose", "robot", "sim_time", "current_goal")
            if not hasattr(type(base), name)
        ]
        if missing:
            raise TypeError(
                f"SafetyFilterWrapper needs a zcbf_gym navigation env; "
                f"{type(base).__name__} lacks {missing}"
            )
        filter_method = as_filter_method(method)
        if not isinstance(use_goal, bool):
            raise TypeError(f"use_goal must be a bool, got {use_goal!r}")
        self._robot = base.robot
        if safety_filter is not None:
            if not isinstance(safety_filter, FilterProtocol):
                raise TypeError(
                    "safety_filter must have the filter protocol (robot, config, method, "
                    f"reset, filter), got {type(safety_filter).__name__}"
                )
            if config is not None or method != "cbf-zone":
                raise ValueError("give either safety_filter or config/method, not both")
        else:
            config = _with_env_mount(config, base)
            safety_filter = SafetyFilter(self._robot, config, filter_method)
        #: The filter method's name (``safety_filter.filter_method`` is the object).
        self.method, self.use_goal = safety_filter.method, use_goal
        self.safety_filter = safety_filter
        self.last_diagnostics: FilterDiagnostics | None = None
        self._base = base
        self._find_sensors()

    def _find_sensors(self) -> None:
        """Find, in the chain below, where ``scan``, ``odometry_pose`` and ``scan_time`` are
        read (what ``get_wrapper_attr`` would walk to every step)."""
        self._sensor_owners = {
            name: _attribute_owner(self.env, name)
            for name in ("scan", "odometry_pose", "scan_time")
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        observation, info = self.env.reset(seed=seed, options=options)
        self._find_sensors()  # an attribute set on a wrapper below since the last look
        self.safety_filter.reset()
        self.last_diagnostics = None
        info.update(_idle_info())
        return observation, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        nominal_action = validate_action(action, "SafetyFilterWrapper action")
        base = self._base
        u_nom = self._robot.action_to_input(nominal_action)
        goal = base.current_goal if self.use_goal else None
        # Through the wrapper chain, not from ``unwrapped``: a wrapper below (e.g.
        # SensorFaultWrapper) may change what the robot's sensors deliver.
        u_safe, diagnostics = self.safety_filter.filter(
            u_nom, self._sensor("scan"), self._sensor("odometry_pose"), base.sim_time, goal,
            scan_time=self._scan_time(),
        )  # fmt: skip
        self.last_diagnostics = diagnostics
        safe_action = self._robot.input_to_action(u_safe)
        if base.render_mode is not None:
            base.set_render_overlay("safety_filter", filter_overlays(self, diagnostics))
        observation, reward, terminated, truncated, info = self.env.step(safe_action)
        info.update(_step_info(diagnostics, nominal_action, safe_action))
        return observation, reward, terminated, truncated, info

    def _sensor(self, name: str) -> Any:
        """``self.env.get_wrapper_attr(name)``, read from the owner found at reset."""
        owner = self._sensor_owners[name]
        if owner is _DYNAMIC:
            return self.env.get_wrapper_attr(name)
        if owner is None:
            raise AttributeError(f"no env below SafetyFilterWrapper has {name!r}")
        return getattr(owner, name)

    def _scan_time(self) -> float | None:
        """The scan's stamp [s] if a wrapper below reports one (else: taken now)."""
        if self._sensor_owners["scan_time"] is None:
            return None
        try:
            return self._sensor("scan_time")
        except AttributeError:
            return None


#: :func:`_attribute_owner`'s answer when a class in the chain makes up attributes
#: (``__getattr__``): only ``get_wrapper_attr`` itself can tell who answers.
_DYNAMIC = object()


def _attribute_owner(env: gym.Env, name: str) -> Any:
    """The env (or wrapper) of ``env``'s chain whose ``name`` ``env.get_wrapper_attr(name)``
    returns: the first, from the top, whose class or instance holds it; ``None`` if none.

    Found without reading the attribute (a property may need a reset first, and
    SensorFaultWrapper's scan freezes on its first read), so it is looked up once instead
    of walking the chain every step.
    """
    while True:
        if hasattr(type(env), "__getattr__"):
            return _DYNAMIC
        if hasattr(type(env), name) or name in getattr(env, "__dict__", {}):
            return env
        if not isinstance(env, gym.Wrapper):
            return None
        env = env.env


def _idle_info() -> dict[str, Any]:
    """The filter keys before the first step (same keys and shapes as a step's)."""
    return {
        "filter_mode": "goal-seeking",
        "filter_n_active": 0,
        "filter_n_tracks": 0,
        "filter_intervened": False,
        "filter_action_nominal": np.zeros(2, dtype=np.float32),
        "filter_action_safe": np.zeros(2, dtype=np.float32),
        "filter_h_min": float("nan"),
        "filter_status": "reset",
        "filter_solve_time": 0.0,
    }


def _step_info(
    diagnostics: FilterDiagnostics, nominal_action: np.ndarray, safe_action: np.ndarray
) -> dict[str, Any]:
    """The filter keys of a step; the actions as new float32 arrays (``nominal_action``
    clipped to ``[-1, 1]``, as the robot reads it)."""
    # np.minimum/np.maximum: the same values as np.clip, at a third of its call overhead.
    nominal_action = np.minimum(np.maximum(nominal_action, -1.0), 1.0)
    return {
        "filter_mode": diagnostics.mode,
        "filter_n_active": int(diagnostics.n_active),
        "filter_n_tracks": int(diagnostics.n_tracks),
        "filter_intervened": bool(diagnostics.intervened),
        "filter_action_nominal": nominal_action.astype(np.float32),
        "filter_action_safe": safe_action.astype(np.float32),
        "filter_h_min": float(diagnostics.h_min),
        "filter_status": diagnostics.status,
        "filter_solve_time": float(diagnostics.solve_time),
    }


def _with_env_mount(config: FilterConfig | None, base: gym.Env) -> FilterConfig | None:
    """``config`` with the env's LiDAR mount as its ``sensor_mount``.

    The env gives its scan in the sensor frame, so the filter must compose the same mount:
    a config that leaves ``sensor_mount`` at ``(0, 0, 0)`` gets the env's; one that names
    another mount contradicts the env and is refused.
    """
    lidar = getattr(base, "lidar_config", None)
    mount = tuple(getattr(lidar, "mount", (0.0, 0.0, 0.0)))
    if mount == (0.0, 0.0, 0.0):
        return config
    if config is None:
        return FilterConfig(sensor_mount=mount)
    if config.sensor_mount == (0.0, 0.0, 0.0):
        return dataclasses.replace(config, sensor_mount=mount)
    if config.sensor_mount != mount:
        raise ValueError(
            f"FilterConfig.sensor_mount {config.sensor_mount} differs from the env's LiDAR "
            f"mount {mount}"
        )
    return config
