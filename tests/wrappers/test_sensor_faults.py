"""SensorFaultWrapper below SafetyFilterWrapper: faults reach the filter, which holds or
brakes, says so in ``filter_status``, and never hits a static obstacle."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import zcbf_gym
from zcbf_gym.envs.scenario import Arena, Box, Circle, Obstacle, Scenario
from zcbf_gym.wrappers import SafetyFilterWrapper, SensorFault, SensorFaultWrapper

gym.register_envs(zcbf_gym)

# A wall 0.6 m ahead and a disc beside the way: the adversarial nominal (full speed
# straight ahead) is in the wall's zone when the faults start at 1 s.
FAULT_SCENE = Scenario(
    arena=Arena(-2.0, -3.0, 5.0, 3.0),
    obstacles=(Obstacle(Box(0.3, 1.2), (0.75, 0.0)), Obstacle(Circle(0.15), (0.3, 0.6))),
    start=(0.0, 0.0, 0.0),
    goals=((3.0, 0.0),),
    name="faults",
)
STEPS = 40  # 4 s: the robot would reach the wall within 2.5 s unfiltered


def run(faults: tuple[SensorFault, ...], seed: int) -> tuple[list[str], bool, SafetyFilterWrapper]:
    env = gym.make("zcbf_gym/Navigation-v0", scenario=FAULT_SCENE)
    wrapped = SafetyFilterWrapper(SensorFaultWrapper(env, faults))
    wrapped.reset(seed=seed)
    statuses, collided = [], False
    for _ in range(STEPS):
        _, _, terminated, truncated, info = wrapped.step(np.array([1.0, 0.0]))
        statuses.append(info["filter_status"])
        collided |= info["collision"]
        if terminated or truncated:
            break
    return statuses, collided, wrapped


# (fault, statuses expected at steps 10..29, i.e. during the 1 s..3 s window)
CASES = {
    "freeze": (SensorFault("freeze", 1.0, 1.0), {"stale-scan-hold", "stale-scan-brake"}),
    "drop": (SensorFault("drop", 1.0, 1.0), {"stale-scan-hold", "stale-scan-brake"}),
    "delay-short": (SensorFault("delay", 1.0, 1.0, (0.3, 0.0)), {"stale-scan-hold"}),
    "delay-long": (SensorFault("delay", 1.0, 1.0, (0.8, 0.0)), {"stale-scan-brake"}),
    "jump-distance": (SensorFault("odometry-jump", 1.0, 1.0, (0.3, 0.0)), {"odometry-jump-brake"}),
    "jump-angle": (SensorFault("odometry-jump", 1.0, 1.0, (0.0, 0.5)), {"odometry-jump-brake"}),
}


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("name", sorted(CASES))
def test_each_fault_is_reported_and_the_robot_never_collides(name: str, seed: int) -> None:
    fault, expected = CASES[name]
    statuses, collided, _ = run((fault,), seed)
    assert not collided
    assert len(statuses) == STEPS  # nothing ended the episode early
    assert expected <= set(statuses[10:30]), statuses
    assert set(statuses[:10]) <= {"ok"}  # before the fault
    assert statuses[-1] == "ok" or name == "delay-short"  # recovered after it


def test_a_fault_free_wrapper_changes_nothing() -> None:
    statuses, collided, wrapped = run((), 0)
    env = gym.make("zcbf_gym/Navigation-v0", scenario=FAULT_SCENE)
    bare = SafetyFilterWrapper(env)
    bare.reset(seed=0)
    for _ in range(STEPS):
        bare.step(np.array([1.0, 0.0]))
    np.testing.assert_array_equal(wrapped.unwrapped.odometry_pose, bare.unwrapped.odometry_pose)
    assert not collided and set(statuses) == {"ok"}


def test_the_filter_reads_the_sensors_through_the_chain() -> None:
    env = SensorFaultWrapper(
        gym.make("zcbf_gym/Navigation-v0", scenario=FAULT_SCENE),
        (SensorFault("odometry-jump", 0.0, 1.0, (0.5, 0.0)),),
    )
    wrapped = SafetyFilterWrapper(env)
    wrapped.reset(seed=0)
    true_pose = wrapped.unwrapped.odometry_pose
    np.testing.assert_allclose(env.odometry_pose, true_pose + np.array([0.5, 0.0, 0.0]))
    assert wrapped.env.get_wrapper_attr("odometry_pose")[0] == pytest.approx(true_pose[0] + 0.5)
    # The filter saw the jumped pose from the start: its tracks sit 0.5 m further on.
    bare = SafetyFilterWrapper(gym.make("zcbf_gym/Navigation-v0", scenario=FAULT_SCENE))
    bare.reset(seed=0)
    for env_ in (wrapped, bare):
        env_.step(np.array([0.0, 0.0]))
    shifted = wrapped.last_diagnostics.perception.centers
    expected = bare.last_diagnostics.perception.centers + np.array([0.5, 0.0])
    np.testing.assert_allclose(shifted, expected)


def test_bad_faults_are_rejected() -> None:
    env = gym.make("zcbf_gym/Navigation-v0", scenario=FAULT_SCENE)
    with pytest.raises(ValueError, match=r"faults\[0\]\.kind must be one of 'freeze'"):
        SensorFaultWrapper(env, (SensorFault("melt", 1.0),))
    with pytest.raises(ValueError, match=r"faults\[0\]\.duration must be a real number > 0"):
        SensorFaultWrapper(env, (SensorFault("drop", 1.0, 0.0),))
    with pytest.raises(TypeError, match=r"SensorFaultWrapper\.faults\[0\] must be a SensorFault"):
        SensorFaultWrapper(env, (("drop", 1.0),))
    with pytest.raises(ValueError, match=r"faults\[0\]\.start must be finite"):
        SensorFaultWrapper(env, (SensorFault("drop", float("nan")),))
    with pytest.raises(ValueError, match=r"SensorFaultWrapper\.history must be a real number > 0"):
        SensorFaultWrapper(env, (), history=0.0)
