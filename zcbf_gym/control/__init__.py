"""Control: ellipse barriers, buffer zones, the CBF safety QP, CLF, MPCs and the filter.

The policies built on the CLF and the MPC are :mod:`zcbf_gym.policies`.
"""

from zcbf_gym.control.barriers import (
    DISTANCE_MODELS,
    Barrier,
    BarrierValues,
    CBFRows,
    barrier,
    barrier_names,
    cbf_rows,
    closest_points,
    exact_barrier,
    get_barrier,
    lookahead_point,
    polar_radius,
    radial_barrier,
    register_barrier,
)
from zcbf_gym.control.clf import CLFConfig, CLFController, CLFSolution
from zcbf_gym.control.config import FilterConfig
from zcbf_gym.control.filter import FILTER_METHODS, FilterDiagnostics, SafetyFilter
from zcbf_gym.control.methods import (
    FilterMethod,
    filter_method_names,
    get_filter_method,
    register_filter_method,
)
from zcbf_gym.control.mpc import MPCConfig, MPCSolution, NominalMPC, SafeMPC
from zcbf_gym.control.safety_qp import QPResult, SafetyQP, project_to_input_set
from zcbf_gym.control.zones import (
    BLEND_PROFILES,
    StuckDetector,
    ZoneActivation,
    activate_zones,
    blend_weight,
)

__all__ = [
    "BLEND_PROFILES",
    "DISTANCE_MODELS",
    "FILTER_METHODS",
    "Barrier",
    "BarrierValues",
    "CBFRows",
    "CLFConfig",
    "CLFController",
    "CLFSolution",
    "FilterConfig",
    "FilterDiagnostics",
    "FilterMethod",
    "MPCConfig",
    "MPCSolution",
    "NominalMPC",
    "QPResult",
    "SafeMPC",
    "SafetyFilter",
    "SafetyQP",
    "StuckDetector",
    "ZoneActivation",
    "activate_zones",
    "barrier",
    "barrier_names",
    "blend_weight",
    "cbf_rows",
    "closest_points",
    "exact_barrier",
    "filter_method_names",
    "get_barrier",
    "get_filter_method",
    "lookahead_point",
    "polar_radius",
    "project_to_input_set",
    "radial_barrier",
    "register_barrier",
    "register_filter_method",
]
