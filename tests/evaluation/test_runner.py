"""The evaluation runner: CLI end to end, files and tables, resume, backends agree."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from zcbf_gym import cli
from zcbf_gym.evaluation import runner
from zcbf_gym.evaluation.runner import Job, episode_path, job_key, run_jobs, strip_timings
from zcbf_gym.evaluation.suites import random_jobs
from zcbf_gym.policies import POLICIES, register_policy

STEPS = 25


def parse_markdown(path: Path) -> tuple[list[str], list[list[str]]]:
    lines = [line for line in path.read_text().splitlines() if line.startswith("|")]
    cells = [[cell.strip() for cell in line.strip("|").split("|")] for line in lines]
    assert set(lines[1]) <= {"|", "-"}  # the separator row
    return cells[0], cells[2:]


@pytest.mark.slow
def test_cli_evaluate_writes_episodes_index_tables_figures(tmp_path: Path, capsys) -> None:
    out = tmp_path / "results"
    argv = ["evaluate", "--out", str(out), "--methods", "cbf-zone,none", "--scenarios",
            "paper-static-1,paper-static-5", "--seeds", "0-1", "--max-steps", str(STEPS),
            "--workers", "1", "--quiet"]  # fmt: skip
    assert cli.main(argv) == 0
    assert "8 episodes (8 run, 0 resumed)" in capsys.readouterr().out
    index = json.loads((out / "index.json").read_text())
    assert len(index) == 8
    assert {(r["method"], r["scenario"], r["seed"]) for r in index} == {
        (m, s, seed)
        for m in ("cbf-zone", "none")
        for s in ("paper-static-1", "paper-static-5")
        for seed in (0, 1)
    }
    with (out / "index.csv").open() as handle:
        assert len(list(csv.DictReader(handle))) == 8
    for row in index:
        payload = json.loads((out / "episodes" / f"{row['key']}.json").read_text())
        assert len(payload["steps"]["time"]) == STEPS == payload["summary"]["steps"]
        assert payload["summary"]["truncated"] and payload["summary"]["collisions"] == 0
        with (out / "episodes" / f"{row['key']}.csv").open() as handle:
            rows = list(csv.DictReader(handle))
        assert len(rows) == STEPS and float(rows[-1]["time"]) == pytest.approx(2.5)
    header, body = parse_markdown(out / "tables" / "table_ii.md")
    assert header == ["method", "1 obs", "5 obs", "10 obs", "20 obs"]
    assert [row[0] for row in body] == ["MPC-CBF-Zone", "Nominal (unfiltered)"]
    for row in body:  # measured layouts have a positive time, the others none
        assert float(row[1]) > 0 and float(row[2]) > 0 and row[3:] == ["-", "-"]
    header, body = parse_markdown(out / "tables" / "table_iii.md")
    assert header == ["method", "1: p1", "5: p1"]
    assert all(cell == "-" for row in body for cell in row[1:])  # 2.5 s reach no goal
    header, body = parse_markdown(out / "tables" / "outcomes.md")
    assert len(body) == 4 and all(row[2] == "2" and row[4] == "0" for row in body)
    with (out / "tables" / "table_ii.csv").open() as handle:
        assert next(csv.reader(handle))[0] == "method"
    assert (out / "figures" / "fig5_paper-static-5.png").stat().st_size > 1000
    assert (out / "figures" / "fig8_paper-static-1.png").exists()


def test_resume_runs_only_missing_episodes(tmp_path: Path, monkeypatch) -> None:
    calls: list[str] = []
    original = runner.run_job

    def counting(job: dict) -> dict:
        calls.append(job["method"])
        return original(job)

    monkeypatch.setattr(runner, "run_job", counting)
    first = [Job("none", "paper-static-1", seed, 5) for seed in (0, 1)]
    report = run_jobs(first, tmp_path, backend="serial", progress=False)
    assert len(calls) == 2 and len(report.ran) == 2 and not report.skipped
    more = [*first, Job("none", "paper-static-1", 2, 5), Job("cbf-zone", "paper-static-1", 0, 5)]
    report = run_jobs(more, tmp_path, backend="serial", progress=False)
    assert len(calls) == 4 and len(report.ran) == 2 and len(report.skipped) == 2
    assert len(report.index) == 4
    # A changed time limit is a different episode; a half-written file does not count.
    (tmp_path / "episodes" / f"{job_key(first[0])}.json").write_text('{"key": ')
    report = run_jobs([first[0], Job("none", "paper-static-1", 0, 6)], tmp_path,
                      backend="serial", progress=False)  # fmt: skip
    assert len(calls) == 6 and not report.skipped


@pytest.mark.slow
def test_process_pool_and_serial_give_identical_payloads(tmp_path: Path) -> None:
    jobs = [Job("cbf-zone", "paper-dynamic", 0, 15), Job("nmpc-cbf", "paper-static-5", 1, 10)]
    serial = run_jobs(jobs, tmp_path / "serial", backend="serial", progress=False)
    pooled = run_jobs(jobs, tmp_path / "pool", backend="process", workers=2, progress=False)
    for row in serial.index:
        a = json.loads((tmp_path / "serial" / "episodes" / f"{row['key']}.json").read_text())
        b = json.loads((tmp_path / "pool" / "episodes" / f"{row['key']}.json").read_text())
        assert strip_timings(a) == strip_timings(b)
    assert [r["key"] for r in serial.index] == [r["key"] for r in pooled.index]


@pytest.mark.slow
def test_ray_backend_matches_serial(tmp_path: Path) -> None:
    ray = pytest.importorskip("ray", reason="the Ray backend needs the 'distributed' extra")
    jobs = [Job("none", "paper-static-1", seed, 8) for seed in (0, 1)]
    serial = run_jobs(jobs, tmp_path / "serial", backend="serial", progress=False)
    remote = run_jobs(jobs, tmp_path / "ray", backend="ray", workers=2, ray_address="local",
                      progress=False)  # fmt: skip
    assert not ray.is_initialized()  # the runner shuts down the instance it started
    assert sorted(remote.ran) == sorted(serial.ran)
    for key in serial.ran:
        a = json.loads((tmp_path / "serial" / "episodes" / f"{key}.json").read_text())
        b = json.loads((tmp_path / "ray" / "episodes" / f"{key}.json").read_text())
        assert strip_timings(a) == strip_timings(b)


def test_random_suite_jobs_and_table(tmp_path: Path) -> None:
    from zcbf_gym.evaluation.tables import random_suite_table

    jobs = random_jobs(["none"], count=2, max_steps=5, densities=((5, 0), (5, 5)))
    assert len(jobs) == 4 and len({job_key(j) for j in jobs}) == 4
    report = run_jobs(jobs, tmp_path, backend="serial", progress=False)
    payloads = [json.loads((tmp_path / "episodes" / f"{k}.json").read_text()) for k in report.ran]
    moving = {p["job"]["scenario"]: sum(p["obstacles"]["moving"]) for p in payloads}
    assert moving == {"random-s5-d0": 0, "random-s5-d5": 5}
    header, body = random_suite_table(report.index)
    assert header[:3] == ["static", "moving", "method"]
    assert [row[:4] for row in body] == [["5", "0", "Nominal (unfiltered)", "2"],
                                         ["5", "5", "Nominal (unfiltered)", "2"]]  # fmt: skip


def test_random_suite_summary_puts_densities_side_by_side() -> None:
    from zcbf_gym.evaluation.tables import random_suite_summary

    def row(method: str, static: int, success: bool, collisions: int = 0) -> dict:
        return {"method": method, "success": success, "collisions": collisions,
                "generator": {"n_static": static, "n_dynamic": 0}}  # fmt: skip

    rows = [row("none", 5, True), row("none", 5, False, 1), row("none", 20, False, 2),
            row("cbf-zone", 5, True), row("cbf-zone", 20, True), row("cbf-zone", 20, True),
            {"method": "none", "success": True, "collisions": 9}]  # fmt: skip
    header, body = random_suite_summary(rows)  # the last row is no random-suite episode
    assert header == ["method", "episodes per density", "5 static, 0 moving",
                      "20 static, 0 moving", "collisions"]  # fmt: skip
    assert body == [["MPC-CBF-Zone", "1-2", "1.00", "1.00", "0"],
                    ["Nominal (unfiltered)", "1-2", "0.50", "0.00", "3"]]  # fmt: skip
    assert random_suite_summary([row("mpc-all", 40, True)])[1] == [["MPC-All", "1", "1.00", "0"]]


def test_job_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match="unknown method"):
        Job("teleport", "paper-static-1", 0, 10)
    with pytest.raises(ValueError, match=r"Job\.seed"):
        Job("none", "paper-static-1", -1, 10)
    with pytest.raises(ValueError, match=r"Job\.max_steps must be an int >= 1, got 0"):
        Job("none", "paper-static-1", 0, 0)
    with pytest.raises(TypeError, match=r"Job\.seed must be an int >= 0, got True"):
        Job("none", "paper-static-1", True, 10)
    with pytest.raises(TypeError, match=r"Job\.policy must be a str"):
        Job("none", "paper-static-1", 0, 10, policy=None)
    with pytest.raises(TypeError, match=r"workers must be an int >= 1, got 2.0"):
        run_jobs([], "unused", workers=2.0)
    with pytest.raises(ValueError, match="backend"):
        run_jobs([], "unused", backend="threads")
    with pytest.raises(ValueError, match=r"Job\.policy: method 'mpc-base' plans"):
        Job("mpc-base", "paper-static-1", 0, 10, policy="clf")


def test_a_barrier_job_checks_its_name_keeps_default_keys_and_runs_it(tmp_path: Path) -> None:
    default = Job("cbf-zone", "paper-static-1", 0, 30)
    exact = Job("cbf-zone", "paper-static-1", 0, 30, barrier="exact")
    assert "barrier" not in default.to_dict() and Job.from_dict(exact.to_dict()) == exact
    # The default's key is what it was before the field existed (the baseline's file name).
    assert job_key(default) == job_key(Job("cbf-zone", "paper-static-1", 0, 30, barrier=""))
    assert job_key(default) != job_key(exact)
    with pytest.raises(ValueError, match=r"Job\.barrier must be one of 'radial', 'exact'"):
        Job("cbf-zone", "paper-static-1", 0, 30, barrier="elliptic")
    with pytest.raises(TypeError, match=r"Job\.barrier must be a str"):
        Job("cbf-zone", "paper-static-1", 0, 30, barrier=None)
    with pytest.raises(ValueError, match=r"Job\.barrier: method 'nmpc-cbf' learns its barrier"):
        Job("nmpc-cbf", "paper-static-1", 0, 30, barrier="exact")
    report = run_jobs([exact], tmp_path, backend="serial", progress=False)
    payload = json.loads(episode_path(tmp_path, job_key(exact)).read_text())
    assert payload["job"]["barrier"] == "exact" and len(report.ran) == 1


class _Spin:
    """Turns on the spot at full rate: unlike any built-in policy at a goal straight ahead."""

    def predict(self, observation, state=None, episode_start=None):
        return np.array([-1.0, 1.0], dtype=np.float32), state


def test_policy_override_drives_the_episode_and_changes_the_key(tmp_path: Path) -> None:
    register_policy("test-spin", lambda env: _Spin())
    try:
        default = Job("none", "paper-static-1", 0, 4)
        spin = Job("none", "paper-static-1", 0, 4, policy="test-spin")
        assert job_key(default) == job_key(Job("none", "paper-static-1", 0, 4, policy=""))
        assert job_key(default) != job_key(spin)
        assert Job.from_dict(spin.to_dict()) == spin
        report = run_jobs([default, spin], tmp_path, backend="serial", progress=False)
    finally:
        POLICIES.pop("test-spin")
    rows = {row["key"]: row for row in report.index}
    assert rows[job_key(default)]["policy"] == "mpc"
    assert rows[job_key(spin)]["policy"] == "test-spin"
    steps = json.loads(episode_path(tmp_path, job_key(spin)).read_text())["steps"]
    assert steps["w_nominal"] == pytest.approx([2.84] * 4)  # burger's w_max [rad/s]
    assert max(steps["v_nominal"]) <= 0.0


def test_saved_model_keys_follow_the_file_content(tmp_path: Path) -> None:
    model = tmp_path / "model.zip"
    model.write_bytes(b"first")
    job = Job("none", "paper-static-1", 0, 4, policy=f"ppo:{model}")
    first = job_key(job)
    model.write_bytes(b"second")
    assert job_key(job) != first


def test_outcome_table_averages_times_over_successes_only() -> None:
    from zcbf_gym.evaluation.tables import OUTCOME_HEADER, outcome_table

    def row(success: bool, time: float, ratio: float | None) -> dict:
        return {"scenario": "s", "method": "none", "success": success, "collisions": 0,
                "min_clearance": 0.5, "time": time, "time_ratio": ratio,
                "intervention_rate": 0.0, "controller_time_mean": 0.001,
                "filter_step_time_mean": 0.002}  # fmt: skip

    header, body = outcome_table(
        [row(True, 30.0, 1.5), row(False, 60.0, None), row(True, 40.0, 2.0)]
    )
    cells = dict(zip(header, body[0], strict=True))
    assert header[2:] == OUTCOME_HEADER
    assert cells["success rate"] == "0.67" and cells["time to goal [s]"] == "35"
    assert cells["time / lower bound"] == "1.75"


def test_rebuild_indexes_what_several_runs_wrote(tmp_path: Path, capsys) -> None:
    common = ["--out", str(tmp_path), "--scenarios", "paper-static-1", "--max-steps", "3"]
    common += ["--workers", "1", "--no-figures", "-q"]
    assert cli.main(["evaluate", *common, "--methods", "none", "--seeds", "0"]) == 0
    assert cli.main(["evaluate", *common, "--methods", "cbf-zone", "--seeds", "0-1"]) == 0
    last = json.loads((tmp_path / "index.json").read_text())
    assert {row["method"] for row in last} == {"cbf-zone"}  # each run indexes its own jobs
    capsys.readouterr()
    assert cli.main(["evaluate", "--out", str(tmp_path), "--rebuild", "--no-figures"]) == 0
    assert "3 episodes on disk" in capsys.readouterr().out
    rows = json.loads((tmp_path / "index.json").read_text())
    assert sorted((row["method"], row["seed"]) for row in rows) == [
        ("cbf-zone", 0), ("cbf-zone", 1), ("none", 0)
    ]  # fmt: skip
    _, body = parse_markdown(tmp_path / "tables" / "outcomes.md")
    assert sorted((row[1], row[2]) for row in body) == [
        ("MPC-CBF-Zone", "2"), ("Nominal (unfiltered)", "1")
    ]  # fmt: skip
    with pytest.raises(SystemExit, match="no episodes"):
        cli.main(["evaluate", "--out", str(tmp_path / "empty"), "--rebuild"])
    with pytest.raises(SystemExit, match="first_seed must be an int >= 0"):
        cli.main(["evaluate", "--out", str(tmp_path), "--suite", "random", "--first-seed", "-1"])
