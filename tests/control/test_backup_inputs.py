"""When the filter tries its backup MPC: the back-off after failures."""

from __future__ import annotations

from zcbf_gym.control.backup_inputs import BackupBackoff


def test_backoff_doubles_per_failure_up_to_the_maximum_and_a_success_ends_it() -> None:
    backoff = BackupBackoff(0.5, 2.0)
    assert backoff.allows(0.0)
    backoff.record(0.0, success=False)
    assert not backoff.allows(0.4) and backoff.allows(0.5)
    backoff.record(0.5, success=False)  # waits 1.0 s
    assert not backoff.allows(1.4) and backoff.allows(1.5)
    backoff.record(1.5, success=False)  # 2.0 s (the maximum)
    backoff.record(3.5, success=False)  # still 2.0 s
    assert not backoff.allows(5.4) and backoff.allows(5.5)
    backoff.record(5.5, success=True)
    assert backoff.allows(5.6)
    backoff.record(5.6, success=False)  # back to the first wait
    assert not backoff.allows(6.0) and backoff.allows(6.1)
    backoff.reset()
    assert backoff.allows(5.6)
