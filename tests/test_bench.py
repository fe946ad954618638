"""``rollwalk bench``: the installed command emits a complete report; targets are judged right."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rollwalk.bench import (
    RATIO_TARGETS,
    TARGETS,
    evaluate_targets,
    format_comparison,
    format_table,
    step_ratios,
)
from rollwalk.benchmarks import stats_us

# the contract, written out here on purpose (not imported from rollwalk.bench): a key
# dropped from the implementation must fail this test
TIMING_KEYS = (
    "wbc_tick_us",
    "footstep_qp_us",
    "lqr_step_us",
    "rolling_mpc_us",
    "planner_tick_us",
    "estimator_tick_us",
)
SIMULATORS = ("mujoco", "pybullet")
LOOP_SCENARIOS = ("rolling", "hybrid-obstacle", "walking", "hybrid-walk", "steering")


def _command() -> list[str]:
    """The installed console script (next to this interpreter first), else ``python -m rollwalk.cli``."""
    beside = Path(sys.executable).with_name("rollwalk")
    if beside.exists():
        return [str(beside)]
    found = shutil.which("rollwalk")
    return [found] if found else [sys.executable, "-m", "rollwalk.cli"]


def _assert_stats(stats: dict, where: str) -> None:
    assert "error" not in stats, f"{where}: {stats.get('error')}"
    assert "skipped" not in stats, f"{where} was skipped: {stats.get('skipped')}"
    assert math.isfinite(stats["median"]) and math.isfinite(stats["p99"]), where
    assert stats["median"] > 0 and stats["p99"] >= stats["median"], where
    assert isinstance(stats["n"], int) and stats["n"] > 0, where


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> dict:
    # From an empty directory: the benchmarks must come from the installed package, not the checkout.
    cwd = tmp_path_factory.mktemp("bench")
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    done = subprocess.run(
        [*_command(), "bench", "--quick", "--json"],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout)  # stdout is nothing but the JSON (no simulator banners)


def test_quick_json_has_every_timing_key(report):
    for key in TIMING_KEYS:
        assert key in report, key
        _assert_stats(report[key], key)
        assert "skipped" not in report[key], f"{key} must always be measured"


def test_quick_json_has_machine_info(report):
    machine = report["machine"]
    for field in ("cpu", "cores", "python", "numpy", "pinocchio", "mujoco", "pybullet", "date"):
        assert machine.get(field), field
    assert report["robot"] == "wheeled-biped" and "robot_spec" not in report  # no --robot: the shipped one


def test_bench_on_a_robot_that_cannot_step_skips_the_stepping_scenarios(monkeypatch):
    """``run_benchmarks(robot="upkie")``: the report names the robot, the WBC replay and the
    estimator time Upkie's model, and a stepping scenario is skipped with the reason, not an
    error. Only the stepping scenario is asked for (each section's list patched), so that no
    closed-loop run is needed: the WBC replays synthetic states of Upkie's own model."""
    pytest.importorskip("upkie_description")
    from rollwalk import bench

    monkeypatch.setattr(bench, "WBC_SCENARIOS", ("hybrid-obstacle",))
    monkeypatch.setattr(bench, "LOOP_SCENARIOS", ("hybrid-obstacle",))
    monkeypatch.setattr(bench, "SIM_STEP_SCENARIO", "hybrid-obstacle")
    from rollwalk.benchmarks import estimation, wbc

    timed_masses: list[float] = []  # [kg] of the models the WBC and the estimator were timed on

    def time_controller(robot, *args, **kwargs):
        timed_masses.append(robot.total_mass)
        return original_time_controller(robot, *args, **kwargs)

    class StateEstimator(estimation.StateEstimator):
        def __init__(self, robot, *args, **kwargs):
            timed_masses.append(robot.total_mass)
            super().__init__(robot, *args, **kwargs)

    original_time_controller = wbc.time_controller
    monkeypatch.setattr(wbc, "time_controller", time_controller)
    monkeypatch.setattr(estimation, "StateEstimator", StateEstimator)
    results = bench.run_benchmarks(quick=True, robot="upkie")
    upkie_mass = bench.BenchRobot.resolve("upkie").model.total_mass
    assert len(timed_masses) == 3 and timed_masses == pytest.approx([upkie_mass] * 3)  # 2 solvers + estimator
    assert results["robot"] == "upkie"
    refusal = "robot 'upkie' cannot run 'hybrid-obstacle': it needs mode(s) ['step']"
    assert refusal in results["wbc_states"]["hybrid-obstacle"]["skipped"]
    assert refusal in results["real_time_factor"]["hybrid-obstacle"]["skipped"]
    assert refusal in results["session_step"]["skipped"]
    for sim in SIMULATORS:
        assert refusal in results["sim_io_us"][sim]["skipped"]
    _assert_stats(results["wbc_tick_us"], "wbc_tick_us on upkie's synthetic states")
    assert results["wbc_states"]["synthetic"]["states"] == 200
    _assert_stats(results["estimator_tick_us"], "estimator_tick_us on upkie")
    table = bench.format_table(results)
    assert "robot upkie" in table.splitlines()[0]
    assert f"skipped: {refusal}" in table
    compared = format_comparison({"machine": {}}, results).splitlines()  # an old report: no "robot"
    assert compared[0].startswith("old: robot wheeled-biped,") and compared[1].startswith("new: robot upkie,")


def test_bench_robot_resolves_as_run_does():
    """A spec path is recorded with its spec's name; the closed-loop configs are prepared with
    the robot's size-dependent values (Scenario.prepare), as ``rollwalk run --robot`` prepares them."""
    pytest.importorskip("upkie_description")
    from rollwalk.bench import BenchRobot
    from rollwalk.benchmarks.closed_loop import scenario_config
    from rollwalk.robot.spec import known_robots
    from rollwalk.scenarios import get_scenario

    path = str(known_robots()["upkie"])
    by_path = BenchRobot.resolve(path)
    assert (by_path.name, by_path.spec_name) == (path, "upkie")
    assert by_path.model.wheel_radius == pytest.approx(0.05)
    bench_config = scenario_config("rolling", "mujoco", 0.3, "upkie")
    scenario = get_scenario("rolling")
    run_config = scenario.defaults()
    run_config.robot, run_config.duration_s = "upkie", 0.3
    assert bench_config == scenario.prepare(run_config)
    assert bench_config.planner != scenario_config("rolling", "mujoco", 0.3).planner  # the robot's sizes


def test_quick_json_has_wbc_breakdown_and_recorded_states(report):
    breakdown = report["breakdown_us"]
    assert {"configuration", "assembly", "level_0"} <= set(breakdown)
    assert all(math.isfinite(v) and v >= 0 for v in breakdown.values())
    for name in ("rolling", "hybrid-obstacle"):
        _assert_stats(report["wbc_tick_by_scenario_us"][name], f"wbc on {name}")
    assert "skipped" not in report["wbc_tick_by_scenario_us"]["rolling"]


def test_quick_json_has_sim_steps_and_closed_loop_runs(report):
    for sim in SIMULATORS:
        _assert_stats(report["sim_step_us"][sim], f"sim_step_us[{sim}]")
        # what the loop calls: MuJoCo reads the referee's contacts and slip in one call
        contacts = ("referee_contacts",) if sim == "mujoco" else ("contacts", "wheel_contact_slip")
        for method in ("read_sensors", "ground_truth", *contacts):
            _assert_stats(report["sim_io_us"][sim][method], f"sim_io_us[{sim}][{method}]")
    loops = report["real_time_factor"]
    for name in LOOP_SCENARIOS:
        runs = loops[name]
        assert "skipped" not in runs, f"{name} was skipped: {runs.get('skipped')}"
        for sim in SIMULATORS:
            run = runs[sim]
            assert "error" not in run, run.get("error")
            assert math.isfinite(run["real_time_factor"]) and run["real_time_factor"] > 0
            assert 0 < run["simulated_s"] <= run["requested_s"] + 1e-9
            assert run["fell"] == bool(run["fall_reason"])


def test_quick_json_judges_every_target(report):
    assert set(report["targets"]) == set(TARGETS) | set(RATIO_TARGETS)
    for key, entry in report["targets"].items():
        assert entry["met"] in (True, False, None), key
        assert entry["target"]
    assert report["targets"]["wbc_tick_us"]["met"] is not None


def test_quick_table_renders_the_report(report):
    table = format_table(report)
    for key in TIMING_KEYS:
        assert key in table
    assert "sim_step_us[mujoco]" in table and "closed loop" in table
    assert "in MuJoCo steps of this run" in table


def test_quick_json_has_ratios_to_the_mujoco_step(report):
    ratios = report["ratios_to_mujoco_step"]
    step = report["sim_step_us"]["mujoco"]["median"]
    assert ratios["mujoco_step_us"] == step
    assert ratios["wbc_tick"] == pytest.approx(report["wbc_tick_us"]["median"] / step)
    for name in LOOP_SCENARIOS:
        run = report["real_time_factor"][name]["mujoco"]
        assert ratios["loop_tick"][name] == pytest.approx(
            run["tick_mean_us"] / run["stage_us"]["sim"]["median"]
        )
        assert ratios["loop_tick"][name] > ratios["wbc_in_loop"][name] > 0
        assert ratios["loop_tick_cpu"][name] == pytest.approx(
            run["tick_cpu_mean_us"] / run["stage_us"]["sim"]["median"]
        )
        assert ratios["loop_tick_cpu"][name] > ratios["wbc_in_loop"][name]


def test_compare_prints_two_reports_side_by_side(report, tmp_path):
    old = tmp_path / "old.json"
    old.write_text(json.dumps(report))
    done = subprocess.run(
        [*_command(), "bench", "--compare", str(old), "--input", str(old)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    line = next(x for x in done.stdout.splitlines() if x.startswith("wbc_tick_us (median)"))
    assert line.split()[-1] == "1.000"  # the same report on both sides


@pytest.mark.parametrize("content", [None, "{not json", "[1, 2]"])
def test_compare_with_a_bad_report_is_one_line_exit_2(tmp_path, content):
    path = tmp_path / "old.json"
    if content is not None:
        path.write_text(content)
    done = subprocess.run(
        [*_command(), "bench", "--compare", str(path), "--input", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "rollwalk: error:" in done.stderr


# ---------------------------------------------------------------------- no subprocess
def _fake(median: float, p99: float) -> dict:
    return {"median": median, "p99": p99, "n": 10}


def test_targets_are_met_only_within_every_limit():
    results = {
        "wbc_tick_us": _fake(140.0, 401.0),  # p99 over
        "footstep_qp_us": _fake(19.0, 90.0),  # only the median counts
        "lqr_step_us": _fake(5.5, 6.0),
        "rolling_mpc_us": {"error": "boom"},
        "planner_tick_us": _fake(50.0, 50.0),  # on the limit is met
        "real_time_factor": {
            "rolling": {"mujoco": {"real_time_factor": 4.5}, "pybullet": {"real_time_factor": 0.5}},
            "hybrid-obstacle": {"skipped": "not yet"},
        },
    }
    t = evaluate_targets(results)
    assert t["wbc_tick_us"]["met"] is False
    assert t["footstep_qp_us"]["met"] is True
    assert t["lqr_step_us"]["met"] is False
    assert t["rolling_mpc_us"]["met"] is None
    assert t["planner_tick_us"]["met"] is True
    assert t["real_time_factor"]["met"] is True  # PyBullet is not held to the target
    assert t["real_time_factor"]["measured"] == {"rolling/mujoco": 4.5}
    results["real_time_factor"]["hybrid-obstacle"] = {"mujoco": {"real_time_factor": 3.9}}
    assert evaluate_targets(results)["real_time_factor"]["met"] is False
    assert evaluate_targets({})["real_time_factor"]["met"] is None


def test_stats_us_median_and_p99():
    s = stats_us(list(range(1, 101)))
    assert s == {"median": 50.5, "p99": pytest.approx(99.01), "n": 100}
    assert stats_us([])["n"] == 0


def test_step_ratios_and_their_targets():
    results = {
        "sim_step_us": {"mujoco": _fake(40.0, 80.0)},
        "wbc_tick_us": _fake(100.0, 300.0),  # 2.5 steps: on the limit; p99 3× the median: over
        "estimator_tick_us": _fake(20.0, 30.0),
        "real_time_factor": {
            "rolling": {
                "mujoco": {
                    "tick_mean_us": 220.0,
                    "tick_cpu_mean_us": 176.0,
                    "stage_us": {"sim": _fake(44.0, 60.0), "wbc": _fake(110.0, 200.0)},
                }
            },
            "hybrid-obstacle": {"skipped": "not yet"},
        },
    }
    r = step_ratios(results)
    assert r["wbc_tick"] == 2.5 and r["estimator_tick"] == 0.5
    assert r["wbc_tick_p99_over_median"] == 3.0
    assert r["loop_tick"] == {"rolling": 5.0} and r["wbc_in_loop"] == {"rolling": 2.5}
    assert r["loop_tick_cpu"] == {"rolling": 4.0}
    t = evaluate_targets(results)
    assert t["ratio.wbc_tick"]["met"] is True
    assert t["ratio.wbc_tick_p99_over_median"]["met"] is False
    assert t["ratio.loop_tick"]["met"] is True
    results["real_time_factor"]["rolling"]["mujoco"]["tick_mean_us"] = 230.0
    assert evaluate_targets(results)["ratio.loop_tick"]["met"] is False
    assert evaluate_targets({})["ratio.loop_tick"]["met"] is None
    text = format_comparison(results, {"machine": {}})
    assert "ratio wbc_tick" in text and "real_time_factor" not in text


def test_the_session_step_target_reads_the_session_section():
    assert evaluate_targets({"session_step": {"ratio": 1.02}})["ratio.session_step"]["met"] is True
    assert evaluate_targets({"session_step": {"ratio": 1.3}})["ratio.session_step"]["met"] is False
    assert evaluate_targets({})["ratio.session_step"]["met"] is None


def test_quick_report_has_the_session_step_against_the_runner_tick(report):
    session = report["session_step"]
    assert len(session["runner_tick_us"]) == len(session["session_step_us"]) == len(session["round_ratios"])
    assert 0.5 < session["ratio"] < 2.0
