"""``rollwalk bench``: the benchmark suite (docs/architecture.md) and its targets.

:func:`run_benchmarks` times the real code paths (the measurements live in
:mod:`rollwalk.benchmarks`) and returns one JSON-able dict:

* ``machine`` — CPU model, cores, Python and library versions, UTC date;
* ``robot`` — the robot's name (``--robot``; ``robot_spec`` the spec path when one was given): the
  WBC replay, the estimator and every closed-loop run use it; a scenario it cannot run (stepping
  without a lateral leg joint) is ``{"skipped": reason}``;
* ``wbc_tick_us`` — one :meth:`WholeBodyController.compute` (Configuration + tasks + every priority
  level) over the (state, references) pairs recorded from real closed-loop runs of
  :data:`WBC_SCENARIOS` in MuJoCo (``wbc_tick_by_scenario_us`` per scenario, ``wbc_states`` how they
  were recorded), ``breakdown_us`` the medians of ``WholeBodyController.last_timing_us``;
* ``footstep_qp_us``, ``lqr_step_us``, ``rolling_mpc_us``, ``planner_tick_us``, ``estimator_tick_us``;
* ``sim_step_us`` — ``{sim: stats}``, one control tick of physics inside the ``rolling`` run;
* ``sim_io_us`` — ``{sim: {method: stats}}``, the backend's ``read_sensors``, ``ground_truth``
  and its contact reads (MuJoCo: ``referee_contacts``; PyBullet: ``contacts`` and
  ``wheel_contact_slip``) timed inside a ``rolling`` run;
* ``real_time_factor`` — ``{scenario: {sim: run facts}}`` of whole closed-loop runs at 1 kHz;
* ``session_step`` — one :meth:`rollwalk.Session.step` (the runner's tick plus the observation)
  against one tick of the runner, both over the same ``rolling`` run in MuJoCo, alternated
  :data:`SESSION_ROUNDS` times, which goes first alternating (``session_step_us``,
  ``runner_tick_us``: means per tick of each round; ``ratio``: the median of the rounds' ratios);
* ``ratios_to_mujoco_step`` — the same figures divided by one MuJoCo step measured in this run
  (machines differ by ~2× in absolute speed, much less in these ratios): the WBC tick and the
  estimator over ``sim_step_us["mujoco"]``, each closed-loop MuJoCo run's mean tick (wall, and
  CPU: ``loop_tick_cpu``) and in-loop WBC over that run's own step median, and the WBC's p99 over
  its median;
* ``targets`` — per key the target and whether it is met (``None``: nothing measured); the
  ``ratio.*`` keys are the ones that hold on any machine;
* ``notes`` — what the figures include.

Every timing is ``{"median": µs, "p99": µs, "n": repetitions}``. A scenario that does not exist
yet is reported as ``{"skipped": reason}``; a benchmark that raised as ``{"error": message}``.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from rollwalk.benchmarks.report import (  # noqa: F401 (format_comparison: the CLI's)
    TIMING_KEYS,
    fmt,
    format_comparison,
    is_finite_number,
    median_of,
    step_ratios,
)
from rollwalk.constants import SIMULATORS
from rollwalk.robot.spec import DEFAULT_ROBOT

if TYPE_CHECKING:
    from rollwalk.robot.model import RobotModel

WBC_SCENARIOS = ("rolling", "hybrid-obstacle")
# every scenario the loop-tick target names (issue 17): the paper's rolling and hybrid
# episode, walking, the continuous hybrid gait and steering
LOOP_SCENARIOS = ("rolling", "hybrid-obstacle", "walking", "hybrid-walk", "steering")

SIM_STEP_SCENARIO = "rolling"

# key → (limits, human-readable target); limits: "median"/"p99" upper bounds [µs], "min" lower bound

TARGETS: dict[str, tuple[dict[str, float], str]] = {
    "wbc_tick_us": ({"median": 150.0, "p99": 400.0}, "median ≤ 150 µs, p99 ≤ 400 µs"),
    "footstep_qp_us": ({"median": 20.0}, "median ≤ 20 µs"),
    "lqr_step_us": ({"median": 5.0}, "median ≤ 5 µs"),
    "rolling_mpc_us": ({"median": 100.0}, "median ≤ 100 µs"),
    "planner_tick_us": ({"median": 50.0}, "median ≤ 50 µs"),
    "real_time_factor": ({"min": 4.0}, "≥ 4× real time in MuJoCo (every scenario run)"),
}

#: targets on :func:`step_ratios` (upper bounds, dimensionless): key → (limit, text)
RATIO_TARGETS: dict[str, tuple[float, str]] = {
    "ratio.session_step": (1.1, "Session.step ≤ 1.1 runner ticks (the same tick + an observation)"),
    "ratio.loop_tick": (5.0, "closed-loop tick ≤ 5 MuJoCo steps (every scenario run)"),
    "ratio.wbc_tick": (2.5, "WBC tick (median) ≤ 2.5 MuJoCo steps"),
    "ratio.wbc_tick_p99_over_median": (2.5, "WBC tick p99 ≤ 2.5 × its median"),
}


QUICK_S = 0.3  # [s] simulated time of every closed-loop run with --quick
SESSION_ROUNDS = 4  # rounds of one runner and one session run (the order alternates)
LOOP_S = 3.0  # [s] simulated time of a real-time-factor run
MAX_RECORD_S = 10.0  # [s] cap on a WBC state recording (else the scenario's whole duration)
MAX_REPLAYED_TICKS = 6000  # per scenario and solver: fewer repetitions of long recordings


NOTES = (
    "wbc_tick_us replays, garbage collector off, the (state, references) of every tick of closed-loop "
    "runs in MuJoCo (wbc_states); the WBC inside a closed loop (real_time_factor.*.stage_us.wbc) costs more.",
    "The WBC's compiled (numba) kernels are compiled or loaded from their disk cache when a controller is "
    "made (once after an install: a 1 s stand waited 43-54 s on the shared 2-core VM at load 3.5-5, the "
    "HQP's kernels compiling in a child process; README): no timed figure includes it.",
    "sim_step_us: set_torques + step of one 1 ms control tick, from the rolling closed-loop run's log.",
    "sim_io_us: each backend read call the loop makes, timed inside a rolling run (sensors and ground truth "
    "every tick, contacts and slip at the referee rate: MuJoCo's referee_contacts in one call).",
    "stage_us.sensors_estimator = read_sensors + ground_truth + estimator update; other_mean_us = the rest "
    "of a tick (gait, logging, contact classification, referee).",
    "real_time_factor is over the simulated time that ran (simulated_s): a run stops when the robot falls.",
    "loop_tick (the target): a run's mean wall time per tick over its step median; loop_tick_cpu: its "
    "CPU time per tick (on a loaded machine the wall time also holds the spells other processes ran).",
    "Other work on the machine (machine.load_average_1min) inflates every figure, p99 most.",
    "The planning figures (footstep QP, LQR, MPC, planner tick) are the shipped robot's sizes whatever "
    "the robot: the problems' sizes do not depend on it.",
)


def _record_duration(quick: bool, name: str) -> float:
    """Simulated time [s] of the run whose WBC inputs are recorded: with ``quick`` :data:`QUICK_S`,
    else the scenario's whole duration (capped at :data:`MAX_RECORD_S`), so that a hybrid run
    reaches its obstacle and its single-support ticks are among the states."""
    if quick:
        return QUICK_S
    from rollwalk.errors import ScenarioError
    from rollwalk.scenarios import get_scenario

    try:
        scenario = get_scenario(name)
        return min(scenario.default_duration(scenario.defaults()), MAX_RECORD_S)
    except ScenarioError:
        return QUICK_S  # record_wbc_inputs reports the missing scenario


@dataclass(frozen=True)
class BenchRobot:
    """The robot every section times: ``name`` as given (a known name or a spec path, what the
    closed-loop runs' ``robot`` config key gets), its spec's name and its model."""

    name: str
    spec_name: str
    model: RobotModel

    @classmethod
    def resolve(cls, name: str) -> BenchRobot:
        """ConfigError (one line) for an unknown robot, a missing spec or URDF."""
        from rollwalk.robot.catalog import robot_model
        from rollwalk.robot.spec import load_spec

        spec = load_spec(name)
        return cls(name=name, spec_name=spec.name, model=robot_model(name))


class _Progress:
    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.start = time.perf_counter()

    def __call__(self, message: str) -> None:
        if self.enabled:
            sys.stderr.write(f"rollwalk bench [{time.perf_counter() - self.start:5.1f} s] {message}\n")
            sys.stderr.flush()


def _guarded(keys: tuple[str, ...], results: dict[str, Any], fn: Callable[[], dict[str, Any]]) -> None:
    """Run one benchmark section into ``results``; if it raises, its ``keys`` hold ``{"error": ...}``
    so that the report still has every key and says what broke."""
    try:
        results.update(fn())
    except Exception as exc:  # noqa: BLE001 — one broken part must not hide the others' figures
        for key in keys:
            results.setdefault(key, {"error": f"{type(exc).__name__}: {exc}"})


@contextlib.contextmanager
def _c_stdout_to_stderr() -> Iterator[None]:
    """Send what C libraries print to stdout (PyBullet's banner) to stderr instead, so that
    ``rollwalk bench --json`` prints nothing but the JSON on stdout."""
    try:
        libc = ctypes.CDLL(None)
        sys.stdout.flush()
        libc.fflush(None)
        saved = os.dup(1)
    except (OSError, AttributeError, ValueError):  # no fd 1 (embedded) or no libc: leave it alone
        yield
        return
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        libc.fflush(None)  # the banner sits in C's stdout buffer until flushed
        os.dup2(saved, 1)
        os.close(saved)


def _planning(quick: bool) -> dict[str, Any]:
    from rollwalk.benchmarks import planning

    r = planning.run(quick=quick)
    main = ("footstep_qp_us", "lqr_step_us", "rolling_mpc_us", "planner_tick_us")
    return {k: r[k] for k in main} | {"planning_details_us": {k: v for k, v in r.items() if k not in main}}


def _estimation(quick: bool, robot: BenchRobot) -> dict[str, Any]:
    from rollwalk.benchmarks import estimation

    return estimation.run(quick=quick, robot=robot.model)


def _wbc(quick: bool, bench_robot: BenchRobot) -> dict[str, Any]:
    """WBC ticks over the states recorded from real runs (MuJoCo) of the robot, per scenario and
    all together; both HQP solvers on the same states (the scenario's configured solver is the
    headline). A scenario the robot cannot run is skipped with the reason."""
    from dataclasses import replace

    from rollwalk.benchmarks import closed_loop, stats_us
    from rollwalk.benchmarks.wbc import SOLVERS, TickTimes, default_states, time_controller

    robot, robot_name = bench_robot.model, bench_robot.name
    recorded: dict[str, Any] = {}
    runs: dict[str, tuple[Any, list]] = {}  # scenario → (WBC config, states)
    for name in WBC_SCENARIOS:
        record_s = _record_duration(quick, name)
        try:
            states, facts = closed_loop.record_wbc_inputs(name, "mujoco", record_s, robot_name)
        except closed_loop.ScenarioUnavailable as exc:
            recorded[name] = {"skipped": str(exc)}
            continue
        info = facts.as_dict()
        recorded[name] = {
            "sim": "mujoco",
            "states": len(states),
            **{k: info[k] for k in ("simulated_s", "requested_s", "fell", "fall_reason")},
            "modes": dict(Counter(refs.mode.value for _, refs in states)),
            "phases": dict(Counter(refs.phase.name for _, refs in states)),
        }
        runs[name] = (closed_loop.scenario_config(name, "mujoco", record_s, robot_name).wbc, states)
    if not runs:  # no scenario could run: say so and fall back to synthetic balancing states
        from rollwalk.wbc import WBCConfig

        runs["synthetic"] = (WBCConfig(), default_states(robot, 200 if quick else 1000))
        recorded["synthetic"] = {"states": len(runs["synthetic"][1]), "note": "no recorded run was available"}
    headline_solver = next(iter(runs.values()))[0].solver
    by_scenario: dict[str, Any] = {name: dict(info) for name, info in recorded.items()}  # order kept
    merged = {solver: TickTimes() for solver in SOLVERS}
    for name, (config, states) in runs.items():
        repeats = 1 if quick else max(1, min(3, MAX_REPLAYED_TICKS // max(len(states), 1)))
        for solver in SOLVERS:
            times = time_controller(robot, replace(config, solver=solver), states, repeats)
            merged[solver].extend(times)
            if solver == headline_solver:
                by_scenario[name] = stats_us(times.total_us)
    summary = merged[headline_solver].summary()
    return {
        "wbc_tick_us": summary["wbc_tick_us"],
        "breakdown_us": summary["breakdown_us"],
        "wbc_tick_by_scenario_us": by_scenario,
        "wbc_states": recorded,
        "wbc_solver": headline_solver,
        "wbc_solvers": {solver: times.summary() for solver, times in merged.items()},
        "wbc_qp_failures": summary["qp_failures"],
    }


def _closed_loop(quick: bool, progress: _Progress, robot: str) -> dict[str, Any]:
    from rollwalk.benchmarks import closed_loop
    from rollwalk.benchmarks.sim import step_stats

    loop_s = QUICK_S if quick else LOOP_S
    rtf: dict[str, Any] = {}
    sim_step: dict[str, Any] = {}
    for name in LOOP_SCENARIOS:
        rtf[name] = {}
        for sim in SIMULATORS:
            progress(f"closed loop: {name} in {sim} ({loop_s:g} s simulated)")
            try:
                facts, sim_us = closed_loop.measure_run(name, sim, loop_s, robot)
            except closed_loop.ScenarioUnavailable as exc:
                rtf[name] = {"skipped": str(exc)}
                break
            except Exception as exc:  # noqa: BLE001 — e.g. one simulator missing: report, go on
                rtf[name][sim] = {"error": f"{type(exc).__name__}: {exc}"}
                continue
            rtf[name][sim] = facts.as_dict()
            if name == SIM_STEP_SCENARIO:
                sim_step[sim] = step_stats(sim_us)
    for sim in SIMULATORS:
        sim_step.setdefault(sim, {"skipped": f"no {SIM_STEP_SCENARIO} run in {sim}"})
    return {"real_time_factor": rtf, "sim_step_us": sim_step}


def _session_step(quick: bool, progress: _Progress, robot: str) -> dict[str, Any]:
    """Mean wall time per tick of the runner (``ClosedLoop.run``) and of a recording Session
    stepped with the supervisor's command, on the same config, in alternated rounds; the median
    of the rounds' ratios."""
    from rollwalk.benchmarks import closed_loop
    from rollwalk.loop import ClosedLoop
    from rollwalk.session import Session

    loop_s = QUICK_S if quick else LOOP_S
    try:
        config = closed_loop.scenario_config(SIM_STEP_SCENARIO, "mujoco", loop_s, robot)
    except closed_loop.ScenarioUnavailable as exc:
        return {"session_step": {"skipped": str(exc)}}
    rounds = f"{SESSION_ROUNDS} × 2 × {loop_s:g} s"
    progress(f"session step vs runner tick: {SIM_STEP_SCENARIO} in mujoco ({rounds})")

    def runner() -> float:
        loop = ClosedLoop(config)
        try:
            log = loop.run()
        finally:
            loop.close()
        return loop.wall_time_s / max(log.size, 1) * 1e6

    def session() -> float:
        with Session(config) as stepped:
            obs = stepped.reset()
            ticks, start = 0, time.perf_counter()
            while not obs.done:
                obs = stepped.step()
                ticks += 1
            return (time.perf_counter() - start) / max(ticks, 1) * 1e6

    runner_us, session_us = [], []
    for k in range(SESSION_ROUNDS):  # which goes first alternates: neither always gets a warmer machine
        first, second = (runner, session) if k % 2 == 0 else (session, runner)
        a, b = first(), second()
        runner_us.append(a if first is runner else b)
        session_us.append(b if first is runner else a)
    return {
        "session_step": {
            "scenario": SIM_STEP_SCENARIO,
            "sim": "mujoco",
            "simulated_s": loop_s,
            "runner_tick_us": runner_us,
            "session_step_us": session_us,
            "round_ratios": [b / a for a, b in zip(runner_us, session_us, strict=True)],
            "ratio": float(np.median([b / a for a, b in zip(runner_us, session_us, strict=True)])),
        }
    }


def _sim_io(quick: bool, progress: _Progress, robot: str) -> dict[str, Any]:
    from rollwalk.benchmarks import closed_loop
    from rollwalk.benchmarks.sim import measure_io

    loop_s = QUICK_S if quick else LOOP_S
    out: dict[str, Any] = {}
    for sim in SIMULATORS:
        progress(f"simulator read paths: {SIM_STEP_SCENARIO} in {sim} ({loop_s:g} s simulated)")
        try:
            out[sim] = measure_io(SIM_STEP_SCENARIO, sim, loop_s, robot)
        except closed_loop.ScenarioUnavailable as exc:
            out[sim] = {"skipped": str(exc)}
        except Exception as exc:  # noqa: BLE001 — e.g. one simulator missing: report, go on
            out[sim] = {"error": f"{type(exc).__name__}: {exc}"}
    return {"sim_io_us": out}


def evaluate_targets(results: dict[str, Any]) -> dict[str, Any]:
    """Per target key: the target, the measured figure(s) and ``met`` (``None`` when not measured)."""
    out: dict[str, Any] = {}
    for key, (limits, text) in TARGETS.items():
        entry: dict[str, Any] = {"target": text, "limits": dict(limits)}
        if key == "real_time_factor":
            runs = {
                f"{name}/mujoco": by_sim["mujoco"]["real_time_factor"]
                for name, by_sim in results.get(key, {}).items()
                if isinstance(by_sim.get("mujoco"), dict) and "real_time_factor" in by_sim["mujoco"]
            }
            entry["measured"] = runs
            entry["met"] = all(v >= limits["min"] for v in runs.values()) if runs else None
        else:
            value = results.get(key, {})
            measured = {k: value.get(k) for k in limits}
            entry["measured"] = measured
            if all(is_finite_number(v) for v in measured.values()):
                entry["met"] = all(measured[k] <= limits[k] for k in limits)
            else:
                entry["met"] = None
        out[key] = entry
    ratios = results.get("ratios_to_mujoco_step") or step_ratios(results)
    for key, (limit, text) in RATIO_TARGETS.items():
        if key == "ratio.session_step":  # a ratio to the runner's tick, not to a MuJoCo step
            session = results.get("session_step")
            value = session.get("ratio") if isinstance(session, dict) else None
        else:
            value = ratios.get(key.removeprefix("ratio."))
        measured = value if isinstance(value, dict) else {key.removeprefix("ratio."): value}
        finite = {k: v for k, v in measured.items() if is_finite_number(v)}
        met = all(v <= limit for v in finite.values()) if finite else None
        out[key] = {"target": text, "limits": {"max": limit}, "measured": measured, "met": met}
    return out


def run_benchmarks(quick: bool = False, progress: bool = False, robot: str = DEFAULT_ROBOT) -> dict[str, Any]:
    """Run every benchmark on ``robot`` (a known name or a spec path; ``quick``: few repetitions
    and 0.3 s runs, well under a minute) and return the report described in the module
    docstring; ``progress`` writes steps to stderr. An unknown robot, a missing spec file or an
    uninstalled URDF package raises ConfigError before anything is timed."""
    from rollwalk.benchmarks import machine_info

    bench_robot = BenchRobot.resolve(robot)
    say = _Progress(progress)
    results: dict[str, Any] = {
        "machine": machine_info(),
        "quick": bool(quick),
        "robot": bench_robot.spec_name,
    }
    if bench_robot.name != bench_robot.spec_name:  # a spec path: say which file
        results["robot_spec"] = bench_robot.name
    with _c_stdout_to_stderr():
        say("planning (footstep QP, LQR, MPC, planner tick)")
        _guarded(
            ("footstep_qp_us", "lqr_step_us", "rolling_mpc_us", "planner_tick_us"),
            results,
            lambda: _planning(quick),
        )
        say("state estimator")
        _guarded(("estimator_tick_us",), results, lambda: _estimation(quick, bench_robot))
        say("whole-body controller (recording states from closed-loop runs, then replaying them)")
        _guarded(("wbc_tick_us", "breakdown_us"), results, lambda: _wbc(quick, bench_robot))
        name = bench_robot.name
        _guarded(("real_time_factor", "sim_step_us"), results, lambda: _closed_loop(quick, say, name))
        _guarded(("sim_io_us",), results, lambda: _sim_io(quick, say, name))
        _guarded(("session_step",), results, lambda: _session_step(quick, say, name))
    results["ratios_to_mujoco_step"] = step_ratios(results)
    results["targets"] = evaluate_targets(results)
    results["notes"] = NOTES
    results["elapsed_s"] = time.perf_counter() - say.start
    say("done")
    return results


# ---------------------------------------------------------------------- the table
def _met(flag: Any) -> str:
    return {True: "yes", False: "NO", None: "-"}[flag]


def format_table(results: dict[str, Any]) -> str:
    """A readable report: machine, timings (key, median, p99, n, target, met), closed-loop runs."""
    m = results.get("machine", {})
    lines = [
        f"rollwalk bench{' --quick' if results.get('quick') else ''} — {m.get('date', '?')} — "
        f"robot {results.get('robot', DEFAULT_ROBOT)}",
        f"  {m.get('cpu', '?')}, {m.get('cores', '?')} cores; Python {m.get('python', '?')}, "
        f"numpy {m.get('numpy')}, pinocchio {m.get('pinocchio')}, mujoco {m.get('mujoco')}, "
        f"pybullet {m.get('pybullet')}",
        "",
    ]
    targets = results.get("targets", {})
    rows: list[tuple[str, Any, str, str]] = []  # (label, stats or message, target, met)
    for key in TIMING_KEYS:
        t = targets.get(key, {})
        rows.append((key, results.get(key, {}), t.get("target", ""), _met(t.get("met")) if t else ""))
    for name, stats in results.get("wbc_tick_by_scenario_us", {}).items():
        rows.append((f"  wbc on {name}", stats, "", ""))
    for sim, stats in results.get("sim_step_us", {}).items():
        rows.append((f"sim_step_us[{sim}]", stats, "", ""))
    for sim, by_method in results.get("sim_io_us", {}).items():
        if not isinstance(by_method, dict) or "skipped" in by_method or "error" in by_method:
            rows.append((f"sim_io_us[{sim}]", by_method if isinstance(by_method, dict) else {}, "", ""))
            continue
        for method, stats in by_method.items():
            rows.append((f"  {sim}.{method}", stats, "", ""))
    width = max(len(r[0]) for r in rows) + 2
    lines.append(f"{'key':<{width}}{'median µs':>11}{'p99 µs':>11}{'n':>8}  {'target':<32}met")
    for label, stats, target, met in rows:
        if "median" in stats:
            cells = f"{fmt(stats['median']):>11}{fmt(stats['p99']):>11}{stats.get('n', ''):>8}"
        else:  # skipped or broken: the reason instead of the figures
            why = stats.get("skipped") or stats.get("error") or "not measured"
            prefix = "skipped: " if "skipped" in stats else ("ERROR: " if "error" in stats else "")
            lines.append(f"{label:<{width}}  {prefix}{why}  {target}{'  ' + met if met else ''}")
            continue
        lines.append(f"{label:<{width}}{cells}  {target:<32}{met}")
    breakdown = results.get("breakdown_us", {})
    if isinstance(breakdown, dict) and breakdown and "error" not in breakdown:
        parts = ", ".join(f"{k} {fmt(v)}" for k, v in breakdown.items())
        lines.append(f"  WBC breakdown (medians, µs): {parts}")
    lines += ["", "closed loop at 1 kHz (sim + estimator + planner + WBC + log)"]
    lines.append(
        f"  {'scenario':<18}{'sim':<10}{'× real time':>12}{'simulated s':>14}  "
        f"{'µs: sensors+est/plan/wbc/sim/other':<36}note"
    )
    for name, by_sim in results.get("real_time_factor", {}).items():
        if "skipped" in by_sim or "error" in by_sim:
            lines.append(f"  {name:<18}{'-':<10}  {by_sim.get('skipped') or by_sim.get('error')}")
            continue
        for sim, run in by_sim.items():
            if "real_time_factor" not in run:
                lines.append(f"  {name:<18}{sim:<10}  {run.get('error', run)}")
                continue
            stages = "/".join(
                fmt(run["stage_us"][s]["median"], 0) for s in ("sensors_estimator", "planner", "wbc", "sim")
            )
            stages += "/" + fmt(run["other_mean_us"], 0)
            note = f"fell: {run['fall_reason']}" if run["fell"] else ""
            lines.append(
                f"  {name:<18}{sim:<10}{fmt(run['real_time_factor'], 2):>12}"
                f"{run['simulated_s']:>9.3f}/{run['requested_s']:<4g}  {stages:<36}{note}"
            )
    rtf = targets.get("real_time_factor")
    if rtf:
        lines.append(f"  target {rtf['target']}: met {_met(rtf['met'])}")
        lines.append("  (stage medians; other = mean of the rest of a tick: gait, log, contacts, referee)")
    ratios = results.get("ratios_to_mujoco_step")
    if ratios:
        lines += [
            "",
            f"in MuJoCo steps of this run (one step = {fmt(ratios['mujoco_step_us'])} µs)",
        ]
        lines.append(
            f"  WBC tick {fmt(ratios['wbc_tick'], 2)}× "
            f"(p99/median {fmt(ratios['wbc_tick_p99_over_median'], 2)}), "
            f"estimator {fmt(ratios['estimator_tick'], 2)}×"
        )
        for name, value in ratios["loop_tick"].items():
            cpu = ratios.get("loop_tick_cpu", {}).get(name)
            lines.append(
                f"  {name}: loop tick {fmt(value, 2)}× (CPU {fmt(cpu, 2)}×), "
                f"WBC in the loop {fmt(ratios['wbc_in_loop'][name], 2)}×"
            )
        session = results.get("session_step", {})
        if "ratio" in session:
            lines.append(
                f"  Session.step {fmt(session['ratio'], 3)}× the runner's tick (median of "
                f"{len(session['round_ratios'])} rounds: "
                f"{', '.join(fmt(r, 3) for r in session['round_ratios'])}; "
                f"{session['scenario']} in {session['sim']})"
            )
        for key in RATIO_TARGETS:
            t = targets.get(key)
            if t:
                lines.append(f"  target {t['target']}: met {_met(t['met'])}")
    if "elapsed_s" in results:
        lines += ["", f"benchmarks took {results['elapsed_s']:.1f} s"]
    return "\n".join(lines)
