"""The command line: the installed console script is checked to exist and run outside the
source tree; every other test runs ``python -m rollwalk.cli`` of the interpreter running the
tests, so that it tests the ``rollwalk`` that this interpreter imports (the checkout on
``PYTHONPATH``, else the installed one) and not whichever checkout the console script points at."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROLLWALK = shutil.which("rollwalk") or str(Path(sys.executable).with_name("rollwalk"))
CLI = (sys.executable, "-m", "rollwalk.cli")


def run(*args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env)


def test_console_script_is_installed_and_runs_outside_the_source_tree(tmp_path):
    assert Path(ROLLWALK).exists(), "the rollwalk console script is not installed"
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    out = subprocess.run([ROLLWALK, "--help"], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert out.returncode == 0 and "rollwalk" in out.stdout
    listing = run("list", cwd=tmp_path)
    assert listing.returncode == 0
    names = [line.split()[0] for line in listing.stdout.splitlines() if line.strip()]
    for name in (
        "stand",
        "rolling",
        "rolling-terrain",
        "walking",
        "hybrid-obstacle",
        "hybrid-barrier",
        "hybrid-trench",
    ):
        assert name in names


BAD_INPUT = pytest.mark.parametrize(
    "args, fragment",
    [
        (("run", "no-such-scenario"), "unknown scenario 'no-such-scenario'; choose one of"),
        (("run", "rolling", "--speed", "nan"), "finite"),
        (("run", "rolling", "--speed", "100"), "out of range"),
        (("run", "rolling", "--duration", "-1"), "duration"),
        (("run", "rolling", "--sim", "gazebo"), "invalid choice"),
        (("run", "rolling", "--set", "terrain.max_hieght=0.1"), "no 'max_hieght'"),
        (("run", "rolling", "--set", "terrain.max_height=high"), "expected a number"),
        (("run", "rolling", "--set", "novalue"), "key=value"),
        (("run", "rolling", "--set", "timing.control_dt=0.0015"), "must be a positive integer"),
        (("run", "rolling", "--config", "/no/such/file.toml"), "not found"),
        (("run", "rolling", "--seed", "-3"), "seed"),
        (("run", "rolling", "--set", "timing.physics_dt=1e-7"), "timing.physics_dt"),
        (("run", "rolling", "--set", "noise.gyro=-1"), "noise.gyro"),
        (("run", "rolling", "--set", "video.fps=0", "--video"), "video.fps"),
        (("run", "rolling", "--duration", "0.0004"), "duration_s"),
        (("run", "rolling", "--set", "planner.mpc_horizon=100000"), "mpc_horizon"),
        (("run", "rolling", "--set", "wbc.max_normal_force=-1"), "max_normal_force"),
        (("run", "rolling", "--set", "wbc.levels.bogus=1"), "unknown WBC tasks"),
        (("run", "rolling", "--set", "wbc.weights.com=-1"), "wbc.weights"),
        (("run", "rolling", "--set", "scenario=stand"), "chosen by the SCENARIO argument"),
        (("run", "rolling", "--out", "/proc/rollwalk-cannot-write-here"), "cannot write the outputs"),
        # found by trying (these gave exit 3 with a traceback, a MemoryError, or ran and passed)
        (("run", "rolling", "--set", "planner.lqr_q=0,0,0,0"), "planner.lqr_q"),
        (("run", "rolling", "--set", "planner.lqr_q=0,1e4,0,1e3"), "planner.lqr_q"),
        (("run", "rolling", "--set", "planner.lqr_q=1e308,1,1,1"), "planner.lqr_q"),
        (("run", "walking", "--set", "wbc.cop_fraction=2"), "wbc.cop_fraction"),
        (("run", "rolling-terrain", "--set", "terrain.size_x=1e6"), "heightfield of ≤"),
        (("run", "rolling-terrain", "--set", "terrain.resolution=1e-4"), "heightfield of ≤"),
        (("run", "rolling-terrain", "--set", "terrain.size_y=1e5"), "heightfield of ≤"),
        (("run", "rolling", "--set", "wbc.weights.comm=5"), "unknown WBC tasks ['comm']; known:"),
        (("run", "walking", "--set", "wbc.single_support_weights.comm=5"), "unknown WBC tasks ['comm']"),
        (("run", "walking", "--set", "wbc.single_support_levels.comm=1"), "unknown WBC tasks ['comm']"),
        (("run", "hybrid-obstacle", "--set", "hybrid.swing_rise_fraction=0"), "hybrid.swing_rise_fraction"),
        (
            ("run", "hybrid-obstacle", "--set", "hybrid.weight_shift_duration=0"),
            "hybrid.weight_shift_duration",
        ),
        (("run", "hybrid-obstacle", "--set", "hybrid.lift_clearance=-0.1"), "hybrid.lift_clearance"),
        (("run", "walking", "--set", "planner.step_duration=0.001"), "planner.step_duration"),
        (("run", "rolling", "--set", "wbc.weights.com=1e308"), "wbc.weights.com"),
        (
            ("run", "walking", "--set", "wbc.single_support_weights.com=1e308"),
            "wbc.single_support_weights.com",
        ),
        (
            ("run", "walking", "--set", "planner.footstep_weight_velocity=1e308"),
            "planner.footstep_weight_velocity",
        ),
        (("run", "rolling", "--duration", "0.4"), "too short to judge"),
        (("run", "hybrid-obstacle", "--set", "obstacle.distance=-5"), "obstacle.distance"),
        (("run", "hybrid-obstacle", "--set", "obstacle.inner_edge_y=3"), "off the left wheel's track"),
        (("run", "rolling", "--config", "/dev/null/x.toml"), "not found"),
        (("run", "rolling", "--speed", "0"), "standing still would pass"),  # passed at 0 m
        (("run", "rolling-terrain", "--speed", "0.01"), "standing still would pass"),
        (("run", "hybrid-barrier", "--set", "barrier.overlap=-1"), "nothing to step past"),  # passed
        (("run", "stand", "--duration", "0.002"), "too short to judge"),  # passed after 2 ticks
        (("run", "stand", "--out", ""), "--out: expected a path"),  # wrote into the current directory
        (("tune", "stand", "--param", "wbc.posture_kp=20:80", "--out", "/"), "cannot write the tune record"),
        (("run", "stand", "--robot", "nosuch"), "unknown robot 'nosuch'; known:"),
        (("run", "stand", "--set", "robot=nosuch"), "unknown robot 'nosuch'"),
        (("run", "stand", "--robot", "/no/such/robot.toml"), "robot spec not found"),
        (("run", "stand", "--robot", "/dev/null/x.toml"), "robot spec not found"),
        (("run", "walking", "--robot", "upkie"), "cannot run 'walking': it needs mode(s) ['step']"),
        (("run", "hybrid-obstacle", "--robot", "cookie"), "cannot run 'hybrid-obstacle'"),
        (("sweep", "stand", "--robot", "nosuch", "--duration", "1"), "unknown robot"),
        (("bench", "--quick", "--json", "--robot", "nosuch"), "unknown robot 'nosuch'; known:"),
        (("bench", "--quick", "--robot", "/no/such/robot.toml"), "robot spec not found"),
    ],
)


def _assert_one_line_exit_2(code: int, stderr: str, fragment: str) -> None:
    assert code == 2, stderr
    lines = [line for line in stderr.splitlines() if line.strip() and "pybullet build time" not in line]
    assert len(lines) == 1, stderr
    assert fragment in lines[0]
    assert "Traceback" not in stderr


@BAD_INPUT
def test_bad_input_is_one_line_exit_2_no_traceback(args, fragment, cli_in_process):
    """Every bad input, through ``rollwalk.cli.main`` in this process (conftest.py): the exit
    code, the one stderr line and no Python warning on the way."""
    out = cli_in_process(*args)
    _assert_one_line_exit_2(out.returncode, out.stderr, fragment)
    assert not out.warnings, out.warnings


@pytest.mark.parametrize(
    "args, fragment",
    [
        (("run", "rolling", "--speed", "nan"), "finite"),  # argparse
        (("run", "rolling", "--set", "terrain.max_hieght=0.1"), "no 'max_hieght'"),  # config
        (("run", "stand", "--robot", "nosuch"), "unknown robot 'nosuch'; known:"),
        (("sweep", "stand", "--robot", "nosuch", "--duration", "1"), "unknown robot"),
    ],
)
def test_bad_input_in_a_process_of_its_own(args, fragment):
    """A few of the cases above as ``python -m rollwalk.cli``: the real exit status and stderr,
    import-time output included."""
    out = run(*args)
    _assert_one_line_exit_2(out.returncode, out.stderr, fragment)


def test_malformed_toml_is_reported(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[terrain\nmax_height = 0.1\n")
    out = run("run", "rolling", "--config", str(bad))
    assert out.returncode == 2 and "malformed TOML" in out.stderr
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    assert run("run", "rolling", "--config", str(binary)).returncode == 2
    typed = tmp_path / "typed.toml"
    typed.write_text('seed = true\n[timing]\nphysics_dt = "fast"\n')
    out = run("run", "rolling", "--config", str(typed))
    assert out.returncode == 2 and "seed=True" in out.stderr
    typed.write_text('[timing]\nphysics_dt = "fast"\n')
    out = run("run", "rolling", "--config", str(typed))
    assert out.returncode == 2 and "timing.physics_dt='fast'" in out.stderr  # the error names the section


def test_interrupt_saves_the_partial_results_and_exits_130(tmp_path):
    import signal
    import time

    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.Popen(
        [*CLI, "run", "rolling", "--duration", "60", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        # a shell that starts the test suite in the background (`./.ci/run &`) hands its
        # children SIGINT ignored, and Python then keeps it ignored: give the CLI the
        # disposition a terminal user's process has
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    # wait until the loop runs (this line is printed once the simulator is built), then a bit more
    for line in proc.stderr:
        if "running rolling" in line:
            break
    time.sleep(3.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["interrupted"] and not metrics["success"] and 0 < metrics["duration_s"] < 60
    with np.load(tmp_path / "log.npz") as log:
        assert 0 < log["time"].shape[0] < 60_000


def test_show_config_reaches_every_section(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[terrain]\nmax_height = 0.05\n")
    out = run(
        "run",
        "rolling-terrain",
        "--show-config",
        "--config",
        str(cfg),
        "--set",
        "terrain.seed=7",
        "--set",
        "planner.step_duration=0.35",
        "--set",
        "wbc.weights.com=2",
        "--speed",
        "0.8",
    )
    assert out.returncode == 0, out.stderr
    config = json.loads(out.stdout)
    assert config["terrain"]["max_height"] == 0.05 and config["terrain"]["seed"] == 7
    assert config["planner"]["step_duration"] == 0.35 and config["wbc"]["weights"]["com"] == 2.0
    assert config["command"]["speed"] == 0.8
    for section in (
        "timing",
        "noise",
        "estimator",
        "fall",
        "criteria",
        "obstacle",
        "barrier",
        "trench",
        "hybrid",
    ):
        assert section in config


def test_run_writes_every_output_and_the_exit_code_follows_success(tmp_path):
    out_dir = tmp_path / "run"
    out = run("run", "stand", "--duration", "1.0", "--out", str(out_dir), "--video", "--seed", "3")
    metrics = json.loads((out_dir / "metrics.json").read_text())
    assert out.returncode == (0 if metrics["success"] else 1), out.stderr
    for key in (
        "scenario",
        "sim",
        "seed",
        "success",
        "fell",
        "duration_s",
        "mean_speed",
        "speed_error",
        "rise_time_s",
        "max_tilt_rad",
        "min_base_height",
        "distance_x",
        "lateral_shift",
        "steps",
        "non_wheel_contacts",
        "obstacle_contacts",
        "qp_failures",
        "wall_time_s",
        "real_time_factor",
        "wbc_tick_us",
        "planner_us",
    ):
        assert key in metrics, key
    assert metrics["seed"] == 3 and metrics["scenario"] == "stand" and metrics["sim"] == "mujoco"
    assert set(metrics["wbc_tick_us"]) == {"median", "p99"}
    with np.load(out_dir / "log.npz") as log:
        assert log["time"].shape[0] == 1000
    plots = {p.name for p in (out_dir / "plots").glob("*.png")}
    assert {
        "com_velocity.png",
        "torques.png",
        "contact_forces.png",
        "footholds.png",
        "snapshots.png",
    } <= plots
    import imageio.v2 as imageio

    frames = imageio.mimread(out_dir / "video.mp4", memtest=False)
    assert 29 <= len(frames) <= 31  # 1 s at 30 fps (a frame every round(1/(fps·dt)) ticks)
    assert frames[0].std() > 5.0  # an image of the scene, not a blank frame


def test_diagnose_reports_every_task_of_the_tick(tmp_path, monkeypatch, cli_in_process):
    monkeypatch.chdir(tmp_path)
    out = cli_in_process("diagnose", "walking", "--time", "1.25", "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["mode"] == "WALK" and report["phase"] in ("LS", "RS") and report["qp_fallback"] is False
    names = {r["name"]: r for r in report["residuals"]}
    assert names["floating_base_dynamics"]["residual"] < 1e-8  # level 0 holds (eq. 15a)
    assert {"com", "base_orientation", "posture"} <= set(names)
    assert any(n.startswith("wheel_centre_") for n in names)  # the swing wheel's task
    assert all(r["level"] >= 1 for r in report["residuals"] if r["name"] == "com")
    table = cli_in_process("diagnose", "stand", "--time", "0.02")
    assert table.returncode == 0 and "floating_base_dynamics" in table.stdout and "holds" in table.stdout
    bad = cli_in_process("diagnose", "stand", "--time", "-1")
    assert bad.returncode == 2 and "out of range" in bad.stderr and "Traceback" not in bad.stderr


def test_negative_numbers_in_exponent_form_are_values_not_options(cli_in_process):
    for text, value in (("-5e-1", -0.5), ("-1.5e0", -1.5), ("-.25", -0.25), ("-1E+0", -1.0)):
        out = cli_in_process("run", "rolling", "--speed", text, "--show-config")
        assert out.returncode == 0, out.stderr
        assert json.loads(out.stdout)["command"]["speed"] == value
    out = cli_in_process("run", "rolling", "--speed", "-inf", "--show-config")
    assert out.returncode == 2 and "expected a finite number" in out.stderr


def _pipe_into(reader: str, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """``rollwalk ARGS | READER`` (stdout only into the pipe; stderr captured)."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    writer = subprocess.Popen([*CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=cwd, env=env)
    consumer = subprocess.Popen(reader, shell=True, stdin=writer.stdout, stdout=subprocess.PIPE, text=True)
    writer.stdout.close()  # only the reader holds the pipe now: it closes it when it exits
    consumed, _ = consumer.communicate(timeout=300)
    err = writer.stderr.read()
    writer.wait(timeout=300)
    return subprocess.CompletedProcess(writer.args, writer.returncode, consumed, err.decode())


def test_a_closed_stdout_is_a_quiet_exit_and_the_results_are_kept(tmp_path):
    out = _pipe_into("true", "list")
    assert "Traceback" not in out.stderr and "BrokenPipe" not in out.stderr and out.stderr == ""
    assert out.returncode == 141
    out = _pipe_into("true", "run", "rolling", "--show-config")
    assert out.stderr == "" and out.returncode == 141
    run_dir = tmp_path / "run"
    out = _pipe_into("true", "run", "stand", "--duration", "1.0", "--quiet", "--out", str(run_dir))
    assert "Traceback" not in out.stderr and "BrokenPipe" not in out.stderr, out.stderr
    assert out.returncode == 141, out.stderr
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["duration_s"] == pytest.approx(1.0)


def test_a_closed_stderr_does_not_abort_a_run(tmp_path):
    """`rollwalk run … 2>&1 | true`: the progress display's writes fail; the run goes on."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    run_dir = tmp_path / "run"
    writer = subprocess.Popen(
        [*CLI, "run", "stand", "--duration", "2.5", "--out", str(run_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=env,
    )
    subprocess.run("true", stdin=writer.stdout)
    writer.stdout.close()
    assert writer.wait(timeout=300) == 141
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["duration_s"] == pytest.approx(2.5) and not metrics.get("error")


def test_a_bench_report_of_the_wrong_shape_is_bad_input(tmp_path):
    report = tmp_path / "r.json"
    report.write_text('{"machine": "x"}')  # an internal AttributeError before
    out = run("bench", "--compare", str(report), "--input", str(report))
    assert out.returncode == 2 and "not a `rollwalk bench --json` report" in out.stderr
    assert "Traceback" not in out.stderr


def test_robots_lists_the_known_robots_with_their_figures():
    out = run("robots", "--json")
    assert out.returncode == 0, out.stderr
    rows = {r["name"]: r for r in json.loads(out.stdout)}
    shipped = rows["wheeled-biped"]
    assert shipped["mass"] == pytest.approx(26.1) and shipped["modes"] == ["roll", "step"]
    for name in ("upkie", "cookie"):
        assert name in rows and (rows[name].get("error") or rows[name]["modes"] == ["roll"])
    table = run("robots")
    assert table.returncode == 0 and "wheeled-biped" in table.stdout and "modes" in table.stdout


def test_a_malformed_robot_spec_is_one_line(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text('name = "bad"\nurdf = "x.urdf"\nbase_link = "b"\nwheel_radius = 0.1\n')
    out = run("run", "stand", "--robot", str(spec))
    assert out.returncode == 2 and "missing key 'wheel_width'" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr


def test_the_cli_runs_numerical_libraries_on_one_thread_as_sweep_workers_do() -> None:
    """A run's figures must not depend on whether it ran alone or in a sweep's worker: both set
    one BLAS/OpenMP thread before NumPy loads (a user's own setting is kept)."""
    import os
    import subprocess
    import sys

    from rollwalk.constants import SINGLE_THREAD_VARIABLES
    from rollwalk.runs import WORKER_THREAD_VARIABLES

    assert WORKER_THREAD_VARIABLES == SINGLE_THREAD_VARIABLES
    code = (
        "import os, rollwalk.cli, numpy; "
        "print(os.environ['OPENBLAS_NUM_THREADS'], os.environ['OMP_NUM_THREADS'])"
    )
    env = {k: v for k, v in os.environ.items() if k not in SINGLE_THREAD_VARIABLES}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["1", "1"]
    env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["2", "1"]
