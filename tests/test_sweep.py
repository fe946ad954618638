"""rollwalk.sweep: grid parsing, the product, the rows, a failing run, bad input, the CLI end to end."""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys

import pytest

from rollwalk.errors import ConfigError
from rollwalk.runs import Outcome, RunSpec, SerialExecutor, configure
from rollwalk.scenarios import get_scenario
from rollwalk.sweep import GridAxis, Progress, make_row, parse_grid, parse_list, product, summarize, sweep


@pytest.fixture
def stand():
    scenario = get_scenario("stand")
    return scenario, scenario.prepare(scenario.defaults())


def test_grid_axes_parse_by_the_key_type_and_reject_bad_input(stand):
    scenario, config = stand
    axis = GridAxis.parse("wbc.posture_kp = 20, 40,80", config)
    assert axis == GridAxis("wbc.posture_kp", (20.0, 40.0, 80.0))
    assert GridAxis.parse("wbc.weights.com=1,2", config).values == (1.0, 2.0)  # a dict entry
    for bad, fragment in [
        ("wbc.posture_kp", "KEY=V1"),
        ("=1,2", "KEY=V1"),
        ("wbc.posture_kp=", "empty value"),
        ("wbc.posture_kp=1,,2", "empty value"),
        ("wbc.posture_kpp=1,2", "unknown config key"),
        ("wbc.posture_kp=a,b", "expected a number"),
        ("wbc.posture_kp=1,1", "repeated"),
        ("seed=1,2", "--seeds"),
    ]:
        with pytest.raises(ConfigError, match=fragment):
            GridAxis.parse(bad, config)
    with pytest.raises(ConfigError, match="twice"):
        parse_grid(["wbc.posture_kp=1,2", "wbc.posture_kp=3"], config)
    with pytest.raises(ConfigError, match="grid point"):  # validated as a whole config
        parse_grid(["timing.physics_dt=1e-7"], config, scenario)
    assert parse_list("0, 1,2", "--seeds", int) == [0, 1, 2]
    for bad in ("", "0,,1", "a", "-1", "1,1"):
        with pytest.raises(ConfigError):
            parse_list(bad, "--seeds", int)
    with pytest.raises(ConfigError, match="choose from"):
        parse_list("mujoco,gazebo", "--sims", str, ("mujoco", "pybullet"))


def test_the_product_is_grid_major_and_numbered(stand):
    _, config = stand
    axes = parse_grid(["wbc.posture_kp=20,40", "planner.planner_dt=0.02,0.04,0.05"], config)
    specs = product(axes, [0, 1], ["mujoco", "pybullet"])
    assert len(specs) == 2 * 3 * 2 * 2 and [s.index for s in specs] == list(range(24))
    assert specs[0] == RunSpec(0, {"wbc.posture_kp": 20.0, "planner.planner_dt": 0.02}, "mujoco", 0)
    assert specs[1].seed == 1 and specs[2].sim == "pybullet" and specs[4].values["planner.planner_dt"] == 0.04
    assert len({(tuple(s.values.items()), s.sim, s.seed) for s in specs}) == 24
    assert len(product([], [0, 1], ["mujoco"])) == 2  # no grid: seeds × sims
    c = configure(config, specs[-1].values, "pybullet", 1)
    assert (c.sim, c.seed, c.noise.seed, c.wbc.posture_kp) == ("pybullet", 1, 1, 40.0)
    assert config.sim == "mujoco"  # the base config is not changed


class _FakeExecutor(SerialExecutor):
    """Runs a fake 'closed loop': posture_kp < 0 raises, otherwise passes when kp ≥ 30."""

    def __init__(self):
        pass

    def run(self, specs):
        for spec in specs:
            try:
                kp = spec.values["k"]
                if kp < 0:
                    raise RuntimeError("the QP blew up")
                m = {
                    "success": kp >= 30,
                    "com_drift": kp / 1000,
                    "failure_reasons": [] if kp >= 30 else ["x"],
                }
                yield Outcome(spec, m)
            except Exception as exc:
                yield Outcome(spec, error=f"{type(exc).__name__}: {exc}")


def test_rows_jsonl_csv_and_a_failing_run_recorded_not_fatal(tmp_path):
    axes = [GridAxis("k", (-1.0, 20.0, 40.0))]
    specs = product(axes, [0, 1], ["mujoco"])
    stream = io.StringIO()
    rows, interrupted = sweep(_FakeExecutor(), specs, tmp_path, "com_drift", Progress(len(specs), stream))
    assert not interrupted and len(rows) == 6
    assert "6/6 runs (4 failed)" in stream.getvalue() and "ETA" in stream.getvalue()
    lines = [json.loads(x) for x in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert lines == rows
    failed = lines[0]
    assert (
        failed["k"] == -1.0
        and failed["success"] is False
        and failed["error"] == "RuntimeError: the QP blew up"
    )
    assert failed["com_drift"] is None and failed["failure_reasons"] == ["error"]
    assert lines[5] == {**lines[5], "k": 40.0, "sim": "mujoco", "seed": 1, "success": True, "com_drift": 0.04}
    from rollwalk.sweep import write_csv

    write_csv(tmp_path / "results.csv", rows[::-1])
    table = list(csv.DictReader(open(tmp_path / "results.csv")))
    assert [r["run"] for r in table] == [str(i) for i in range(6)]
    assert table[2]["failure_reasons"] == "x" and table[0]["error"].startswith("RuntimeError")
    summary = summarize(rows, axes, "com_drift")
    assert [(e["passed"], e["runs"]) for e in summary] == [(0, 2), (0, 2), (2, 2)]
    assert summary[0]["com_drift"] is None and summary[2]["com_drift"] == pytest.approx(0.04)


def test_a_run_that_raises_is_an_outcome(stand):
    scenario, config = stand
    executor = SerialExecutor(scenario, config)
    (outcome,) = executor.run([RunSpec(0, {"wbc.posture_kp": "nope"}, "mujoco", 0)])
    assert outcome.error and "expected a number" in outcome.error
    assert make_row(outcome, "com_drift")["success"] is False


def _cli(*args, cwd=None):
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    return subprocess.run(
        [sys.executable, "-m", "rollwalk.cli", "sweep", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=cwd,
    )


@pytest.mark.parametrize(
    "args, fragment",
    [
        (("stand", "--grid", "wbc.posture_kpp=1,2"), "unknown config key"),
        (("stand", "--grid", "wbc.posture_kp"), "KEY=V1"),
        (("stand", "--grid", "wbc.posture_kp=1,,2"), "empty value"),
        (("stand", "--sims", "mujoco,gazebo"), "choose from"),
        (("stand", "--seeds", "0,x"), "integers"),
        (("stand", "--workers", "0"), "--workers"),
        (("stand", "--set", "wbc.nope=1"), "unknown config key"),
        (("nope",), "unknown scenario"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(args, fragment, tmp_path, cli_in_process):
    out = cli_in_process("sweep", *args, "--out", str(tmp_path / "o"))
    assert out.returncode == 2, out.stderr
    lines = [x for x in out.stderr.splitlines() if x.strip() and "pybullet build time" not in x]
    assert len(lines) == 1 and fragment in lines[0], out.stderr


def test_cli_ray_backend_without_ray_says_what_to_install(tmp_path):
    try:
        import ray  # noqa: F401
    except ImportError:
        out = _cli("stand", "--backend", "ray", "--out", str(tmp_path / "o"))
        assert out.returncode == 2 and 'pip install "rollwalk[ray]"' in out.stderr
    else:  # the message for a missing ray can only be seen where ray is missing (CI: [dev] has no ray)
        pytest.skip("ray is installed")


def test_cli_a_tiny_sweep_end_to_end(tmp_path):
    out_dir = tmp_path / "sw"
    args = ("stand", "--grid", "wbc.posture_kp=20,40", "--duration", "1.0", "--workers", "2")
    done = _cli(*args, "--out", str(out_dir))
    assert done.returncode == 0, done.stderr
    rows = [json.loads(x) for x in (out_dir / "results.jsonl").read_text().splitlines()]
    assert sorted(r["wbc.posture_kp"] for r in rows) == [20.0, 40.0]
    assert all(
        r["success"] and r["sim"] == "mujoco" and r["seed"] == 0 and r["duration_s"] == 1.0 for r in rows
    )
    table = list(csv.DictReader(open(out_dir / "results.csv")))
    assert [r["wbc.posture_kp"] for r in table] == ["20.0", "40.0"]
    assert (out_dir / "pass_rate.png").stat().st_size > 0 and (out_dir / "com_drift.png").exists()
    assert "mean com_drift" in done.stdout and done.stdout.count("100 %") == 2
    assert "2 of 2 runs passed" in done.stdout
    assert "2/2 runs (0 failed)" in done.stderr


TIMING = {"wall_time_s", "real_time_factor", "wbc_tick_us_median"}


def test_cli_ray_rows_equal_the_local_rows(tmp_path):
    """Runs are deterministic for a seed: a 2 × 1 grid on Ray gives the local pool's rows (but
    the timings). Skipped without Ray (the optional extra rollwalk[ray])."""
    pytest.importorskip("ray")
    rows = {}
    for backend in ("local", "ray"):
        args = ("stand", "--grid", "wbc.posture_kp=20,40", "--duration", "1.0", "--workers", "2")
        done = _cli(*args, "--backend", backend, "--quiet", "--out", str(tmp_path / backend))
        assert done.returncode == 0, done.stderr
        lines = [json.loads(x) for x in (tmp_path / backend / "results.jsonl").read_text().splitlines()]
        rows[backend] = sorted(({k: v for k, v in r.items() if k not in TIMING} for r in lines), key=str)
    assert len(rows["ray"]) == 2 and rows["ray"] == rows["local"]


def test_the_process_pool_records_a_run_that_raises_in_a_worker(stand):
    scenario, config = stand
    from rollwalk.runs import ProcessExecutor

    executor = ProcessExecutor(scenario, config, 2)
    try:
        specs = [RunSpec(i, {"wbc.posture_kp": "nope"}, "mujoco", i) for i in range(2)]
        outcomes = sorted(executor.run(specs), key=lambda o: o.spec.index)
    finally:
        executor.close()
    assert [o.spec for o in outcomes] == specs
    assert all("expected a number" in o.error and not o.metrics for o in outcomes)
