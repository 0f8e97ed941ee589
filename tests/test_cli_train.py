"""zcbf-gym train / enjoy: tiny runs into tmp_path, their files, counters and evaluation."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from zcbf_gym import cli
from zcbf_gym.policies import POLICIES

DENSE = ["--n-static", "6", "--n-dynamic", "2", "--arena-size", "5", "5"]


def train(out: Path, *extra: str) -> dict:
    assert cli.main(["train", "--out", str(out), "--quiet", *extra]) == 0
    return json.loads((out / "training.json").read_text())


def enjoy(model: Path, out: Path, *extra: str) -> dict:
    args = ["enjoy", "--model", str(model), "--out", str(out), "--quiet", *extra]
    assert cli.main(args) == 0
    return json.loads((out / "summary.json").read_text())


def progress_rows(run: Path) -> list[dict]:
    with open(run / "logs" / "progress.csv") as table:
        return list(csv.DictReader(table))


def check_counters(summary: dict) -> dict:
    counters = summary["counters"]
    assert counters["steps"] == summary["timesteps"] == summary["config"]["total_timesteps"]
    kinds = counters["collisions_wall"] + counters["collisions_static"]
    assert counters["collisions_static_or_wall"] == kinds
    assert counters["collisions"] == kinds + counters["collisions_moving"]
    assert counters["successes"] <= counters["episodes"]
    return counters


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        (["--batch-size", "1"], "TrainConfig.batch_size"),
        (["--filter", "cbf"], "TrainConfig.filter_method"),
        (["--filter", "none", "--learn-from", "executed"], "TrainConfig.learn_from"),
        (["--n-envs", "0"], "TrainConfig.n_envs"),
    ],
)
def test_bad_training_options_name_the_field(tmp_path: Path, extra: list, field: str) -> None:
    with pytest.raises(SystemExit, match=field):
        cli.main(["train", "--out", str(tmp_path), "--quiet", *extra])
    assert not (tmp_path / "model.zip").exists()


def test_crowded_scenarios_fail_before_training(tmp_path: Path, monkeypatch) -> None:
    from zcbf_gym.envs.generator import GenerationError
    from zcbf_gym.training import trainer

    def crowded(*args, **kwargs):
        raise GenerationError("no valid scenario in 50 attempts: do not fit")

    monkeypatch.setattr(trainer, "resolve_scenario", crowded)
    with pytest.raises(SystemExit, match="zcbf-gym train: error: no valid scenario"):
        cli.main(["train", "--out", str(tmp_path / "run"), "--quiet"])
    assert not (tmp_path / "run").exists()


def test_enjoy_needs_a_model_file(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="is not a file"):
        cli.main(["enjoy", "--model", str(tmp_path / "missing.zip"), "--out", str(tmp_path)])


def test_tiny_unfiltered_run_saves_model_logs_checkpoints_and_enjoys(tmp_path, capsys) -> None:
    run = tmp_path / "run"
    summary = train(
        run,
        *DENSE,
        *("--filter", "none", "--n-envs", "1", "--total-steps", "256", "--n-steps", "128"),
        *("--n-epochs", "1", "--max-episode-steps", "50", "--checkpoint-freq", "128"),
    )
    assert "PPO (none, learn from policy): 256 steps" in capsys.readouterr().out
    counters = check_counters(summary)
    assert counters["episodes"] >= 256 // 50  # every episode ends within 50 steps
    assert counters["filtered_steps"] == 0 and counters["intervention_rate"] is None
    assert summary["throughput"]["steps_per_s"] > 0.0
    assert summary["executed_action_replacements"] is None
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        "ppo_128_steps.zip",
        "ppo_256_steps.zip",
    ]
    assert list((run / "logs").glob("events.out.tfevents.*"))
    rows = progress_rows(run)
    assert len(rows) == 2 and int(rows[-1]["time/total_timesteps"]) == 256
    assert int(rows[-1]["safety/cumulative_cost"]) == counters["collisions"]
    assert float(rows[-1]["time/fps"]) > 0 and float(rows[-1]["time/collection_fps"]) > 0
    # The model drives an episode like any policy; the filter defaults to the trained one.
    episode = enjoy(
        run / "model.zip", tmp_path / "e1", "--scenario", "paper-static-1", "--max-steps", "5"
    )
    assert episode["filter"] == "none" and episode["policy"] == f"ppo:{run / 'model.zip'}"
    assert episode["policy"] not in POLICIES  # enjoy leaves the registry as it found it
    filtered = enjoy(
        run / "checkpoints" / "ppo_128_steps.zip",
        tmp_path / "e2",
        *("--scenario", "paper-static-1", "--filter", "cbf-zone", "--max-steps", "8"),
    )
    assert filtered["filter"] == "cbf-zone" and filtered["steps"] == 8
    assert sum(filtered["mode_steps"].values()) == 8
    assert (tmp_path / "e2" / "paper-static-1.png").exists()
    # ... and through `evaluate`, on the random suite, with and without the filter.
    results = tmp_path / "evaluation"
    args = ["evaluate", "--out", str(results), "--suite", "random", "--density", "3,1"]
    args += ["--count", "2", "--first-seed", "7", "--max-steps", "6", "--workers", "1"]
    args += ["--methods", "cbf-zone,none", "--policy", str(run / "model.zip"), "-q"]
    assert cli.main(args) == 0
    index = json.loads((results / "index.json").read_text())
    assert len(index) == 4 and {row["seed"] for row in index} == {7, 8}
    assert {row["policy"] for row in index} == {f"ppo:{(run / 'model.zip').resolve()}"}
    assert {row["scenario"] for row in index} == {"random-s3-d1"}
    assert (results / "tables" / "random_suite.md").exists()


@pytest.mark.slow
@pytest.mark.parametrize("learn_from", ["policy", "executed"])
def test_filtered_smoke_run_with_two_subprocess_envs(tmp_path: Path, learn_from: str) -> None:
    # SB3's default start method (forkserver) runs fresh worker interpreters: the env
    # factory must import zcbf_gym there by itself.
    run = tmp_path / "run"
    summary = train(
        run,
        *DENSE,
        *("--filter", "cbf-zone", "--learn-from", learn_from, "--n-envs", "2"),
        *("--total-steps", "2048", "--n-steps", "256", "--batch-size", "128", "--n-epochs", "2"),
        *("--max-episode-steps", "100", "--checkpoint-freq", "1024"),
    )
    counters = check_counters(summary)
    assert counters["collisions_static_or_wall"] == 0  # the filter kept off everything static
    assert counters["filtered_steps"] == 2048 and counters["interventions"] > 0
    assert counters["episodes"] >= 2048 // 100
    assert 0.0 < counters["intervention_rate"] < 1.0
    replaced = summary["executed_action_replacements"]
    rows = progress_rows(run)
    assert len(rows) == 4 and float(rows[-1]["safety/intervention_rate_cumulative"]) == (
        pytest.approx(counters["intervention_rate"])
    )
    if learn_from == "executed":
        assert 0 < replaced <= 2048
        fractions = [float(row["rollout/executed_action_fraction"]) for row in rows]
        assert sum(f * 512 for f in fractions) == pytest.approx(replaced)
    else:
        assert replaced is None and "rollout/executed_action_fraction" not in rows[0]
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        "ppo_1024_steps.zip",
        "ppo_2048_steps.zip",
    ]
    episode = enjoy(
        run / "model.zip", tmp_path / "e", "--scenario", "paper-static-1", "--max-steps", "30"
    )
    assert episode["filter"] == "cbf-zone"  # the trained filter, from training.json
    assert episode["steps"] == 30 and episode["collisions"] == 0
