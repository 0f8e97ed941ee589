"""The robot-side core (common, perception, control, policies) runs without the simulator stack.

A fresh interpreter whose meta-path refuses gymnasium, pymunk, stable-baselines3, torch and
matplotlib imports the core modules, builds a :class:`SafetyFilter` and filters one
synthetic scan. Adding such an import to any of these modules (or to ``zcbf_gym/__init__``)
makes the subprocess fail.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import zcbf_gym

BLOCKED = ("gymnasium", "pymunk", "stable_baselines3", "torch", "matplotlib")
CORE_MODULES = (
    "zcbf_gym",
    "zcbf_gym.common",
    "zcbf_gym.perception",
    "zcbf_gym.perception.rosbag",
    "zcbf_gym.perception.carmen",
    "zcbf_gym.perception.readers",
    "zcbf_gym.perception.recording",
    "zcbf_gym.control",
    "zcbf_gym.control.filter",
    "zcbf_gym.control.mpc",
    "zcbf_gym.control.learned_cbf",
    "zcbf_gym.policies",
)

_SCRIPT = """
import importlib, importlib.abc, sys

BLOCKED = {blocked!r}

class Refuse(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {{name!r}} (blocked)", name=name)
        return None

sys.meta_path.insert(0, Refuse())
try:
    import gymnasium
except ModuleNotFoundError:
    pass
else:
    raise SystemExit("the blocker let gymnasium through")

for module in {modules!r}:
    importlib.import_module(module)

import numpy as np
from zcbf_gym.common import ROBOT_PRESETS, LaserScan
from zcbf_gym.control import SafetyFilter

angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
ranges = np.full(360, np.inf)
ranges[np.abs(angles) < 0.3] = 0.4  # a wall 0.4 m ahead
scan = LaserScan(angles[0], angles[1] - angles[0], 0.05, 10.0, ranges)
safety_filter = SafetyFilter(ROBOT_PRESETS["turtlebot3_burger"], method="cbf-zone")
u, diagnostics = safety_filter.filter(np.array([0.2, 0.0]), scan, np.zeros(3), 0.0)
assert diagnostics.n_tracks >= 1, diagnostics
assert u[0] < 0.2, u
loaded = sorted(name for name in sys.modules if name.split(".")[0] in BLOCKED)
assert not loaded, loaded
print("core-ok", diagnostics.mode, diagnostics.status)
"""


def test_core_imports_and_filters_without_the_simulator_stack() -> None:
    root = Path(zcbf_gym.__file__).resolve().parent.parent
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, (str(root), env.get("PYTHONPATH"))))
    script = textwrap.dedent(_SCRIPT).format(blocked=BLOCKED, modules=CORE_MODULES)
    result = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "core-ok" in result.stdout
