"""Value types shared by the simulator and the safety filter.

Nothing here imports pymunk or Gymnasium: a ROS node can use these types on a real robot.
"""

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.observation import ObservationLayout
from zcbf_gym.common.robot_spec import ROBOT_PRESETS, RobotSpec, unicycle_arc, unicycle_step

__all__ = [
    "ROBOT_PRESETS",
    "LaserScan",
    "ObservationLayout",
    "RobotSpec",
    "unicycle_arc",
    "unicycle_step",
]
