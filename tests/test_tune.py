"""rollwalk.tune: parameter ranges, the score, the search on a known objective, the CLI."""

from __future__ import annotations

import json
import random
import subprocess
import sys

import pytest

from rollwalk.errors import ConfigError
from rollwalk.scenarios import get_scenario
from rollwalk.tune import ParameterRange, current_value, executor_batches, score, search


def test_parameter_ranges_parse_and_reject_bad_input():
    r = ParameterRange.parse("planner.step_duration=0.3:0.4")
    assert (r.key, r.low, r.high, r.log) == ("planner.step_duration", 0.3, 0.4, False)
    assert ParameterRange.parse("wbc.weights.com=1:10:log").log
    for bad in ("x", "x=1", "x=2:1", "x=a:b", "x=0:1:log", "x=1:2:lin", "=1:2", "x=1:inf"):
        with pytest.raises(ConfigError):
            ParameterRange.parse(bad)


def test_perturbations_stay_in_range_and_spread_in_log_space():
    rng = random.Random(0)
    r = ParameterRange.parse("k=1:100:log")
    values = [r.perturb(10.0, rng, 2.0) for _ in range(2000)]
    assert all(1.0 <= v <= 100.0 for v in values)
    below = sum(v < 10.0 for v in values) / len(values)
    assert 0.4 < below < 0.6  # symmetric about the centre in log space
    assert r.perturb(1e6, rng, 0.0) == pytest.approx(100.0)  # a centre outside is clipped first


def test_score_counts_success_and_the_completed_fraction():
    assert score({"success": True, "duration_s": 9.0, "requested_duration_s": 9.0}) == 20.0
    assert score({"success": False, "duration_s": 4.5, "requested_duration_s": 9.0}) == 5.0
    # the shape outputs.finalize_metrics gives: completed_duration is a bool
    real = {"success": False, "completed_duration": False, "duration_s": 4.5, "requested_duration_s": 9.0}
    assert score(real) == 5.0
    assert score({"success": False}) == 0.0


def test_search_climbs_a_known_objective_and_records_every_candidate():
    """A fake run passes when x is within 0.05 of 0.8 and otherwise 'falls' the earlier the
    farther it is: the search starts at 0.2 and finds the passing window."""
    ranges = [ParameterRange.parse("x=0:1")]
    calls, records = [], []

    def run(values, sim, seed):
        calls.append((values["x"], sim, seed))
        d = abs(values["x"] - 0.8)
        return {
            "success": d < 0.05,
            "duration_s": 9.0 * max(0.0, 1.0 - d),
            "requested_duration_s": 9.0,
        }

    best_score, best = search(
        ranges, {"x": 0.2}, run, ["mujoco"], [0, 1], 200, seed=1, scale=2.0, record=records.append
    )
    assert len(records) == 200 and records[0]["values"] == {"x": 0.2}
    assert abs(best["x"] - 0.8) < 0.05 and best_score > 39.0
    # a candidate stops at its first run that neither passed nor got through half the duration
    far = [c for c in calls if abs(c[0] - 0.8) > 0.5]
    assert far and all(seed == 0 for _, _, seed in far)


def _objective(values, sim, seed):
    d = abs(values["x"] - 0.8)
    return {"success": d < 0.05, "duration_s": 9.0 * max(0.0, 1.0 - d), "requested_duration_s": 9.0}


class _ReversingExecutor:
    """An executor whose tasks finish in reverse order (as a pool's may), run here."""

    workers = 3

    def map_unordered(self, fn, items):
        results = [(i, fn(None, None, item), None) for i, item in enumerate(items)]
        yield from reversed(results)


def test_a_batched_search_runs_its_candidates_as_executor_tasks_in_order(monkeypatch):
    """``batch=3``: candidates drawn three at a time, each one task of the executor (the tune
    task runs the candidate's runs with the early stop), recorded in candidate order whatever
    order the tasks finish in; ``batch=1`` with an executor is the serial search exactly."""
    import rollwalk.tune as tune

    monkeypatch.setattr(tune, "scenario_runner", lambda base_config, scenario: _objective)
    ranges = [ParameterRange.parse("x=0:1")]
    serial, batched, one = [], [], []
    search(ranges, {"x": 0.2}, _objective, ["mujoco"], [0, 1], 12, seed=1, record=serial.append)
    executor = _ReversingExecutor()
    evaluate = executor_batches(executor, ["mujoco"], [0, 1])
    search(
        ranges,
        {"x": 0.2},
        None,
        ["mujoco"],
        [0, 1],
        12,
        seed=1,
        record=batched.append,
        batch=3,
        evaluate_batch=evaluate,
    )
    search(
        ranges, {"x": 0.2}, None, ["mujoco"], [0, 1], 12, seed=1, record=one.append, evaluate_batch=evaluate
    )
    assert [e["candidate"] for e in batched] == list(range(12)) and batched[0]["values"] == {"x": 0.2}
    assert one == serial  # the same candidates, runs and scores
    for entry in batched:  # each score is that of its own candidate's runs
        runs = [_objective(entry["values"], "mujoco", s) for s in (0, 1)]
        expected = score(runs[0]) + (score(runs[1]) if runs[0]["success"] or score(runs[0]) >= 5.0 else 0.0)
        assert entry["score"] == pytest.approx(expected)
    assert [e["values"] for e in batched] != [e["values"] for e in serial]  # drawn around older bests


def test_current_value_reads_fields_and_dict_entries():
    config = get_scenario("walking").defaults()
    assert current_value(config, "planner.step_duration") == config.planner.step_duration
    assert current_value(config, "wbc.single_support_weights.com") == config.wbc.single_support_weights["com"]
    with pytest.raises(ConfigError, match="no such"):
        current_value(config, "planner.nope")
    with pytest.raises(ConfigError, match="not a number"):
        current_value(config, "sim")


def test_cli_tune_writes_its_record_and_rejects_bad_ranges(tmp_path):
    out = tmp_path / "t.jsonl"
    cmd = [sys.executable, "-m", "rollwalk.cli", "tune", "stand", "--param", "wbc.posture_kp=20:80:log"]
    done = subprocess.run(
        [*cmd, "--budget", "2", "--duration", "0.2", "--out", str(out)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    entries = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(entries) == 2 and entries[0]["values"] == {"wbc.posture_kp": 40.0}
    assert "rollwalk run stand --set wbc.posture_kp=" in done.stdout
    bad = subprocess.run([*cmd[:-1], "wbc.posture_kp=80:20"], capture_output=True, text=True)
    assert bad.returncode == 2 and "LO < HI" in bad.stderr and "Traceback" not in bad.stderr


def test_cli_tune_on_two_workers_records_what_ray_records(tmp_path):
    """``--workers 2`` on the local pool and on Ray: the same candidates, runs and scores (runs
    are deterministic for a seed). Skipped without Ray (the optional extra rollwalk[ray])."""
    pytest.importorskip("ray")
    cmd = [sys.executable, "-m", "rollwalk.cli", "tune", "stand", "--param", "wbc.posture_kp=20:80:log"]
    records = {}
    for backend in ("local", "ray"):
        out = tmp_path / f"{backend}.jsonl"
        args = [
            "--budget",
            "3",
            "--duration",
            "0.3",
            "--workers",
            "2",
            "--backend",
            backend,
            "--out",
            str(out),
        ]
        done = subprocess.run([*cmd, *args], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        records[backend] = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(records["ray"]) == 3 and records["ray"] == records["local"]
