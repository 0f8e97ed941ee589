"""A reset SafetyFilterWrapper runs an episode exactly as a new one does, for every method.

An episode with seed B must not depend on whether an episode with seed A ran before it
(issue "Hardening": 6 of 6 pairs differed for cbf-zone before the tracker and OSQP were
reset afresh). The scenario makes every backup-using method's backup engage.
"""

from __future__ import annotations

import pytest
from support.filter_cases import make_wrapped, toward_goal

from zcbf_gym.control.filter import FILTER_METHODS
from zcbf_gym.wrappers import SafetyFilterWrapper

STEPS = 45


def episode(env: SafetyFilterWrapper, seed: int) -> list[tuple]:
    """Per step: the applied input, mode, status and barrier values (exact bytes)."""
    env.reset(seed=seed)
    record = []
    for _ in range(STEPS):
        _, _, terminated, truncated, _ = env.step(toward_goal(env))
        d = env.last_diagnostics
        record.append((d.u_safe.tobytes(), d.mode, d.status, d.h.tobytes()))
        if terminated or truncated:
            break
    return record


@pytest.mark.parametrize("method", FILTER_METHODS)
def test_seed_b_after_seed_a_equals_seed_b_alone(method):
    after_a = make_wrapped(method)
    episode(after_a, seed=1)
    b_after_a = episode(after_a, seed=2)
    b_alone = episode(make_wrapped(method), seed=2)
    assert len(b_after_a) == len(b_alone)
    first = next(
        (i for i, (x, y) in enumerate(zip(b_after_a, b_alone, strict=True)) if x != y), None
    )
    assert first is None, f"step {first}: {b_after_a[first][1:3]} vs {b_alone[first][1:3]}"
    if method in ("cbf-zone", "mpc-zone", "mpc-all"):
        assert any(mode == "backup" for _, mode, _, _ in b_alone)  # the backup was tested
