"""The ``rollwalk`` command line (docs/scenarios.md; the scenarios come from the registry,
:mod:`rollwalk.scenarios`, so a registered outside scenario runs like a built-in one).

``rollwalk list`` · ``rollwalk run SCENARIO [...]`` · ``rollwalk diagnose SCENARIO --time T [...]`` ·
``rollwalk tune SCENARIO --param KEY=LO:HI [...]`` ·
``rollwalk sweep SCENARIO --grid KEY=V1,V2 [...]`` · ``rollwalk robustness --out DIR [--quick]`` ·
``rollwalk teleop [--scenario NAME]`` ·
``rollwalk bench [--json] [--quick] [--robot NAME|PATH] [--compare OLD.json [--input NEW.json]]`` ·
``rollwalk reproduce [--only NAME ...] [--sims ...] [--out DIR] [--doc FILE]``.
Exit codes: 0 the scenario passed; 1 it ran but failed its criteria; 2 bad input (one line on
stderr, no traceback); 3 an internal error (one line, the traceback in a temporary file);
130 interrupted (the partial results are saved first); 141 stdout is a closed pipe (quiet; a
run's results are saved before anything is printed)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from pathlib import Path

from rollwalk.constants import SIMULATORS, default_to_single_threaded_math
from rollwalk.errors import ConfigError, RollwalkError

default_to_single_threaded_math()  # before NumPy loads (rollwalk.constants); a user's value stays

# argparse takes an argument that starts with "-" for an option unless its private
# ``_negative_number_matcher`` matches it; the stock regex (``^-\d+$|^-\d*\.\d+$`` up to
# Python 3.12) misses exponent forms, so ``--speed -5e-1`` failed with "expected one argument".
# Replacing that regex (every float() spelling of a negative number) is the least hacky fix:
# rewriting argv would have to know which options take a value. No rollwalk option looks like
# a number, so nothing else changes.
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER  # see _NEGATIVE_NUMBER

    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        sys.stderr.write(f"rollwalk: error: {message} (see 'rollwalk --help')\n")
        raise SystemExit(2)


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _int_at_least(low: int):  # noqa: ANN202 - an argparse type
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"expected an integer ≥ {low}, got {text!r}")
        return value

    return parse


_positive_int = _int_at_least(1)
_non_negative_int = _int_at_least(0)


def _path(text: str) -> Path:
    # Path("") is Path("."): an empty --out (e.g. an unset shell variable) would write into,
    # and clear the previous outputs from, the current directory
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty string")
    return Path(text)


def _add_robot_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--robot",
        default=None,
        metavar="NAME|PATH",
        help="robot: a name from 'rollwalk robots' or a spec .toml",
    )


def _add_config_options(parser: argparse.ArgumentParser, *, batch: bool = False) -> None:
    """``--config`` and ``--set`` (every command that builds a scenario config); with ``batch``
    also what ``tune`` and ``sweep`` share: ``--duration``, ``--sims``, ``--seeds``."""
    if batch:
        parser.add_argument("--duration", type=_finite_float, default=None, help="simulated duration [s]")
        parser.add_argument("--sims", default="mujoco", help="comma-separated simulators (default: mujoco)")
        parser.add_argument("--seeds", default="0", help="comma-separated noise seeds (default: 0)")
    _add_robot_option(parser)
    parser.add_argument("--config", type=_path, default=None, help="TOML file applied before --set")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any config field by its dotted key, e.g. terrain.max_height=0.05",
    )


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="rollwalk", description="Planning and whole-body control for wheeled biped robots.")
    from rollwalk import __version__

    parser.add_argument("--version", action="version", version=f"rollwalk {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.add_parser("list", help="list the scenarios and what each shows")
    robots = sub.add_parser("robots", help="list the known robots with their figures")
    robots.add_argument("--json", action="store_true", help="print JSON")

    run = sub.add_parser(
        "run",
        help="run one closed-loop scenario and write metrics, log, plots (and video)",
        epilog="exit codes: 0 passed, 1 failed its criteria, 2 bad input, 3 internal error, 130 interrupted "
        "(partial results saved)",
    )
    run.add_argument("scenario", help="scenario name (see 'rollwalk list')")
    run.add_argument("--sim", choices=SIMULATORS, default=None, help="simulator (default: mujoco)")
    run.add_argument("--seed", type=int, default=None, help="random seed (terrain, sensor noise)")
    run.add_argument("--speed", type=_finite_float, default=None, help="forward speed command v* [m/s]")
    run.add_argument(
        "--yaw-rate", type=_finite_float, default=None, help="yaw-rate command ω* [rad/s] (steering; left +)"
    )
    run.add_argument("--duration", type=_finite_float, default=None, help="simulated duration [s]")
    run.add_argument("--out", type=_path, default=None, help="output directory (default: runs/SCENARIO-SIM)")
    run.add_argument("--video", action="store_true", help="also write video.mp4 and a snapshot strip")
    _add_config_options(run)
    run.add_argument("--quiet", action="store_true", help="no progress display")
    run.add_argument("--show-config", action="store_true", help="print the resolved config as JSON and exit")

    diag = sub.add_parser(
        "diagnose",
        help="run a scenario to one tick and show each WBC task's request and residual there",
    )
    diag.add_argument("scenario", help="scenario name (see 'rollwalk list')")
    diag.add_argument("--time", type=_finite_float, required=True, help="tick to diagnose [s]")
    diag.add_argument("--sim", choices=SIMULATORS, default=None, help="simulator (default: mujoco)")
    diag.add_argument("--seed", type=int, default=None, help="random seed (terrain, sensor noise)")
    diag.add_argument("--speed", type=_finite_float, default=None, help="forward speed command v* [m/s]")
    diag.add_argument("--yaw-rate", type=_finite_float, default=None, help="yaw-rate command ω* [rad/s]")
    _add_config_options(diag)
    diag.add_argument("--json", action="store_true", help="print JSON")

    tune = sub.add_parser(
        "tune",
        help="random search over config keys, scored by closed-loop runs (rollwalk.tune)",
        epilog="example: rollwalk tune walking --param planner.step_duration=0.3:0.42 "
        "--param wbc.single_support_weights.com=3:15:log --sims mujoco,pybullet --seeds 0,1 --budget 40",
    )
    tune.add_argument("scenario", help="scenario name (see 'rollwalk list')")
    tune.add_argument(
        "--param",
        dest="params",
        action="append",
        required=True,
        metavar="KEY=LO:HI[:log]",
        help="a searched config key and its range (repeat)",
    )
    tune.add_argument("--budget", type=int, default=30, help="number of candidates (default: 30)")
    tune.add_argument("--scale", type=_finite_float, default=1.0, help="perturbation scale (default: 1)")
    tune.add_argument("--search-seed", type=int, default=0, help="seed of the search itself")
    tune.add_argument("--out", type=_path, default=Path("tune.jsonl"), help="JSON-lines record (appended)")
    tune.add_argument(
        "--workers", type=int, default=1, help="candidates run in parallel, one per process (default: 1)"
    )
    tune.add_argument("--backend", choices=("local", "ray"), default="local", help="default: local")
    tune.add_argument("--address", default=None, help="with --backend ray: a Ray cluster's address")
    _add_config_options(tune, batch=True)

    sweep = sub.add_parser(
        "sweep",
        help="the cartesian product of closed-loop runs (grid × seeds × sims) on a process pool",
        epilog="example: rollwalk sweep stand --grid wbc.posture_kp=20,40,80 --seeds 0,1 "
        "--sims mujoco,pybullet --duration 2 --workers 2",
    )
    sweep.add_argument("scenario", help="scenario name (see 'rollwalk list')")
    sweep.add_argument(
        "--grid",
        dest="grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="a grid axis (repeat)",
    )
    sweep.add_argument("--workers", type=int, default=None, help="processes (default: usable cores)")
    sweep.add_argument("--backend", choices=("local", "ray"), default="local", help="default: local")
    sweep.add_argument("--address", default=None, help="with --backend ray: a Ray cluster's address")
    sweep.add_argument("--metric", default=None, help="the summarized metric (default: per scenario)")
    _add_config_options(sweep, batch=True)
    sweep.add_argument(
        "--out", type=Path, default=None, help="output directory (default: runs/sweep-SCENARIO)"
    )
    sweep.add_argument("--quiet", action="store_true", help="no progress line")

    robust = sub.add_parser(
        "robustness",
        help="measure the robustness envelope (pushes, model error, friction, delay, noise, terrain) "
        "and write it as markdown with heat maps (docs/robustness.md)",
        epilog="example: rollwalk robustness --out runs/robustness --quick --workers 1 "
        "--doc docs/robustness.md",
    )
    robust.add_argument("--out", type=Path, default=Path("runs") / "robustness", help="output directory")
    robust.add_argument("--quick", action="store_true", help="the quick subset of each study, one seed")
    robust.add_argument("--studies", default=None, help="comma-separated study names (default: all)")
    robust.add_argument("--sims", default=",".join(SIMULATORS), help="comma-separated simulators")
    robust.add_argument("--workers", type=int, default=None, help="processes (default: usable cores)")
    robust.add_argument("--backend", choices=("local", "ray"), default="local", help="default: local")
    robust.add_argument(
        "--doc", type=Path, default=None, help="also replace this file's envelope section (its markers)"
    )
    robust.add_argument(
        "--from",
        dest="rows_from",
        type=Path,
        default=None,
        metavar="RESULTS.jsonl",
        help="run nothing: write the tables from a previous run's results.jsonl",
    )
    robust.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a config override for every run (repeat), e.g. planner.use_mpc=true",
    )

    teleop = sub.add_parser(
        "teleop",
        help="drive a scenario's robot from the keyboard in MuJoCo's viewer, in real time",
        epilog="keys: up/down forward speed, PageUp/PageDown lateral speed, left/right yaw rate, "
        "7/9 hybrid step left/right (hybrid-* scenarios), 8 push, 6 zero command, space pause, "
        "Enter reset. Needs a display (exit 2 without).",
    )
    teleop.add_argument("--sim", choices=("mujoco",), default="mujoco", help="simulator (MuJoCo's viewer)")
    teleop.add_argument(
        "--scenario", default="stand", help="scenario whose arena and setup are used (default: stand)"
    )
    teleop.add_argument("--seed", type=int, default=None, help="random seed (terrain, sensor noise)")
    teleop.add_argument("--max-wall-time", type=_finite_float, default=math.inf, help=argparse.SUPPRESS)
    _add_config_options(teleop)
    fuzz = sub.add_parser(
        "fuzz", help="random, extreme and non-finite inputs through the WBC: torques finite and in limits"
    )
    fuzz.add_argument("--n", type=_positive_int, default=100_000, help="inputs (default 100000)")
    fuzz.add_argument("--seed", type=_non_negative_int, default=0, help="random seed (default 0)")

    repro = sub.add_parser(
        "reproduce",
        help="run each claim of the paper's Section V in both simulators and write REPRODUCING.md",
        epilog="a full run (every claim, both simulators) writes ./REPRODUCING.md and "
        "./docs/images/reproducing/; with --only or --sims the document goes to OUT/REPRODUCING.md. "
        "Exit 0 when every run passed, 1 when one failed (the document says which)",
    )
    repro.add_argument("--only", nargs="+", default=None, metavar="NAME", help="these claims (see --list)")
    repro.add_argument(
        "--sims", default=",".join(SIMULATORS), help="comma-separated simulators (default: both)"
    )
    repro.add_argument("--out", type=_path, default=Path("runs") / "reproduce", help="run directories")
    repro.add_argument("--doc", type=_path, default=None, help="the document (default: see below)")
    repro.add_argument("--no-strips", action="store_true", help="no MuJoCo snapshot strips")
    repro.add_argument("--list", action="store_true", help="list the claims and their commands, and exit")

    bench = sub.add_parser("bench", help="benchmark the real code paths (median and p99)")
    bench.add_argument("--json", action="store_true", help="print JSON")
    bench.add_argument("--quick", action="store_true", help="few repetitions (CI smoke test)")
    _add_robot_option(bench)
    bench.add_argument(
        "--compare",
        type=Path,
        default=None,
        metavar="OLD.json",
        help="print OLD.json and this run side by side",
    )
    bench.add_argument(
        "--input",
        type=Path,
        default=None,
        metavar="NEW.json",
        help="with --compare: a saved report instead of a new run",
    )
    return parser


def _cmd_list() -> int:
    from rollwalk.scenarios import SCENARIOS

    width = max(len(n) for n in SCENARIOS)
    for name, scenario in SCENARIOS.items():
        print(f"{name:<{width}}  {scenario.summary}")
    return 0


def _cmd_robots(args: argparse.Namespace) -> int:
    from rollwalk.robot.catalog import robot_figures_table

    rows = robot_figures_table()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    width = max(14, *(len(r["name"]) for r in rows))
    header = f"{'robot':<{width}} {'mass':>7} {'wheel r':>8} {'CoM z':>6} {'joints':>6}  modes       summary"
    print(header)
    for r in rows:
        if "error" in r:
            print(f"{r['name']:<{width}} {'-':>7} {'-':>8} {'-':>6} {'-':>6}  {'-':<11} {r['error']}")
            continue
        print(
            f"{r['name']:<{width}} {r['mass']:6.2f} kg {r['wheel_radius']:6.3f} m {r['com_height']:5.3f}"
            f" {r['actuated_joints']:>6}  {','.join(r['modes']):<11} {r['summary']}"
        )
    return 0


def resolve_config(args: argparse.Namespace, per_run_duration: bool = False):
    """Scenario defaults → TOML file → CLI flags → ``--set`` overrides, then
    :meth:`Scenario.prepare` (a validated copy; the scenario's default duration unless one was
    set). ``per_run_duration``: an unset duration stays unset (validated on a prepared copy),
    so that each run of a sweep gets the default of its own command and layout."""
    from rollwalk.config import apply_overrides, load_toml
    from rollwalk.scenarios import get_scenario

    scenario = get_scenario(args.scenario)
    config = scenario.defaults()
    if args.config is not None:
        load_toml(config, args.config)
    if args.robot is not None:
        config.robot = args.robot
    if args.sim is not None:
        config.sim = args.sim
    if args.seed is not None:
        config.seed = args.seed
    if args.speed is not None:
        config.command.speed = args.speed
    if getattr(args, "yaw_rate", None) is not None:
        config.command.yaw_rate = args.yaw_rate
    if args.duration is not None:
        config.duration_s = args.duration
    apply_overrides(config, args.overrides)
    prepared = scenario.prepare(config)
    if per_run_duration and config.duration_s is None:
        prepared.duration_s = None
    return scenario, prepared


def _cmd_run(args: argparse.Namespace) -> int:
    from rollwalk.config import to_dict

    scenario, config = resolve_config(args)
    if args.show_config:
        print(json.dumps(to_dict(config), indent=2))
        return 0
    from rollwalk.loop import run_scenario

    out = args.out if args.out is not None else Path("runs") / f"{scenario.name}-{config.sim}"
    result = run_scenario(scenario, config, out_dir=out, video=args.video, progress=not args.quiet)
    m = result.metrics
    verdict = "PASSED" if m["success"] else "FAILED: " + "; ".join(m["failure_reasons"])
    print(f"{scenario.name} [{config.sim}] {verdict}")
    if "mean_speed" in m:
        print(
            f"  mean speed {m['mean_speed']:.3f} m/s, distance {m['distance_x']:.2f} m, real-time factor "
            f"{m['real_time_factor']:.2f}, WBC tick {m['wbc_tick_us']['median']:.0f} µs (median)"
        )
    print(f"  outputs in {out}/")
    return 0 if m["success"] else 1


def _cmd_diagnose(args: argparse.Namespace) -> int:
    from rollwalk.diagnose import diagnose

    args.duration = None
    _, config = resolve_config(args)
    report = diagnose(config, args.time)
    if args.json:
        print(json.dumps({k: v for k, v in report.items() if k != "table"}, indent=2))
        return 0
    ended = report["fall_reason"] or report["error"]
    ended = f" (the run ended first: {ended})" if ended else ""
    where = f"t = {report['time_s']:.3f} s, {report['mode']} {report['phase']}"
    print(f"{report['scenario']} [{report['sim']}] WBC at {where}{ended}")
    print(report["table"])
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from rollwalk.errors import ConfigError
    from rollwalk.sweep import parse_list
    from rollwalk.tune import (
        ParameterRange,
        current_value,
        executor_batches,
        scenario_runner,
        search,
        set_lines,
        write_jsonl,
    )

    args.sim = args.seed = args.speed = None
    scenario, config = resolve_config(args)
    ranges = [ParameterRange.parse(text) for text in args.params]
    start = {r.key: current_value(config, r.key) for r in ranges}
    sims = parse_list(args.sims, "--sims", choices=SIMULATORS)
    seeds = parse_list(args.seeds, "--seeds", kind=int)
    _check_batch_options(args, args.workers)
    try:  # before the first candidate runs: an unwritable record would lose its result
        with open(args.out, "a"):
            pass
    except OSError as exc:
        raise ConfigError(f"cannot write the tune record {args.out}: {exc.strerror or exc}") from None
    record = write_jsonl(args.out)

    def progress(entry) -> None:
        record(entry)
        passed = sum(bool(r["success"]) for r in entry["runs"])
        sys.stderr.write(
            f"rollwalk tune: candidate {entry['candidate']}: score {entry['score']:.1f}, "
            f"{passed} of {len(entry['runs'])} runs passed\n"
        )

    executor = _batch_executor(args, scenario, config, args.workers)
    try:
        best_score, best = search(
            ranges,
            start,
            scenario_runner(config, scenario),
            sims,
            seeds,
            args.budget,
            seed=args.search_seed,
            scale=args.scale,
            record=progress,
            batch=executor.workers,
            evaluate_batch=None if executor.workers == 1 else executor_batches(executor, sims, seeds),
        )
    finally:
        executor.close()
    print(
        f"best score {best_score:.1f} of {20.0 * len(sims) * len(seeds):.0f} (every candidate in {args.out})"
    )
    print(f"rollwalk run {scenario.name} {set_lines(best, start)}")
    return 0


def _batch_executor(args: argparse.Namespace, scenario, config, workers: int):  # noqa: ANN001
    """The executor of ``tune`` and ``sweep`` (:mod:`rollwalk.runs`)."""
    from rollwalk.runs import make_executor

    return make_executor(scenario, config, workers, args.backend, args.address)


def _check_batch_options(args: argparse.Namespace, workers: int) -> None:
    """``--workers``, ``--backend`` and ``--address`` of ``tune`` and ``sweep``: exit 2 on bad
    ones (Ray missing included), before anything is written or run."""
    from rollwalk.runs import import_ray

    if workers < 1:
        raise ConfigError(f"--workers must be ≥ 1, got {workers}")
    if args.address is not None and args.backend != "ray":
        raise ConfigError("--address needs --backend ray")
    if args.backend == "ray":
        import_ray()


def _cmd_sweep(args: argparse.Namespace) -> int:
    from rollwalk import sweep as sw
    from rollwalk.runs import usable_cores

    args.sim = args.seed = args.speed = None
    scenario, config = resolve_config(args, per_run_duration=True)
    axes = sw.parse_grid(args.grid, config, scenario)
    seeds = sw.parse_list(args.seeds, "--seeds", int)
    sims = sw.parse_list(args.sims, "--sims", str, SIMULATORS)
    metric = args.metric or sw.default_metric(config)
    specs = sw.product(axes, seeds, sims)
    workers = args.workers if args.workers is not None else usable_cores()
    _check_batch_options(args, workers)
    workers = min(workers, len(specs))
    out = args.out if args.out is not None else Path("runs") / f"sweep-{scenario.name}"
    sw.prepare_out(out)
    each = "the default duration of each" if config.duration_s is None else f"{config.duration_s:g} s each"
    sys.stderr.write(
        f"rollwalk sweep: {len(specs)} runs of {scenario.name} ({each}) on "
        f"{workers} {'Ray' if args.backend == 'ray' else 'local'} worker{'s' if workers > 1 else ''}\n"
    )
    executor = _batch_executor(args, scenario, config, workers)
    progress = None if args.quiet else sw.Progress(len(specs))
    try:
        rows, interrupted = sw.sweep(executor, specs, out, metric, progress)
    finally:
        executor.close()
    if rows:
        sw.write_csv(out / "results.csv", rows)
    table = sw.summarize(rows, axes, metric)
    if rows and all(r.get(metric) is None for r in rows):
        sys.stderr.write(f"rollwalk sweep: no run reported a metric {metric!r} (see metrics.json of a run)\n")
    print(sw.format_summary(table, axes, metric))
    plots = sw.plot_summary(out, table, axes, metric) if rows else []
    passed = sum(bool(r["success"]) for r in rows)
    files = ["results.jsonl"] + (["results.csv"] if rows else []) + [p.name for p in plots]
    print(f"{passed} of {len(rows)} runs passed; results in {out}/ ({', '.join(files)})")
    if interrupted:
        sys.stderr.write(f"rollwalk: interrupted after {len(rows)} of {len(specs)} runs (those are saved)\n")
        return 130
    return 0


def _cmd_robustness(args: argparse.Namespace) -> int:
    from rollwalk import robustness
    from rollwalk.runs import import_ray, usable_cores
    from rollwalk.sweep import parse_list

    sims = parse_list(args.sims, "--sims", str, SIMULATORS)
    studies = robustness.select(args.studies)
    workers = args.workers if args.workers is not None else usable_cores()
    if workers < 1:
        raise ConfigError(f"--workers must be ≥ 1, got {workers}")
    if args.backend == "ray":
        import_ray()
    from rollwalk.config import apply_overrides
    from rollwalk.scenarios import get_scenario

    apply_overrides(get_scenario("stand").defaults(), args.overrides)  # a bad key: before any run
    command = "rollwalk robustness" + (" --quick" if args.quick else "")
    if args.studies:
        command += f" --studies {args.studies}"
    if args.sims != ",".join(SIMULATORS):
        command += f" --sims {args.sims}"
    command += "".join(f" --set {o}" for o in args.overrides)
    text = robustness.main(
        args.out,
        args.quick,
        sims,
        workers,
        args.backend,
        studies,
        args.doc,
        command,
        args.overrides,
        args.rows_from,
    )
    print(text)
    print(f"rollwalk robustness: results in {args.out}/ (robustness.md, results.jsonl, heat maps)")
    return 0


def _cmd_teleop(args: argparse.Namespace) -> int:
    from rollwalk.teleop import teleop_main

    args.speed = args.duration = None
    _, config = resolve_config(args)
    return teleop_main(config, args.max_wall_time)


def _read_report(path: Path) -> dict:
    try:
        report = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"no such bench report: {path}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path} is not a `rollwalk bench --json` report: {exc}") from None
    if not isinstance(report, dict) or not isinstance(report.get("machine"), dict):
        raise ConfigError(f"{path} is not a `rollwalk bench --json` report (no 'machine' entry)")
    return report


def _compare(old: dict, new: dict, paths: str) -> str:
    """The side-by-side table; a report of the wrong shape is bad input, not an internal error."""
    from rollwalk.bench import format_comparison

    try:
        return format_comparison(old, new)
    except (AttributeError, KeyError, TypeError, ValueError) as exc:
        raise ConfigError(
            f"{paths}: not `rollwalk bench --json` reports ({type(exc).__name__}: {exc})"
        ) from None


def _cmd_fuzz(args: argparse.Namespace) -> int:
    """Exit 0 when every input gave finite torques within the limits and nothing escaped, else 1."""
    from rollwalk.loop import write_progress
    from rollwalk.wbc.fuzz import fuzz

    def progress(done: int, report) -> None:  # noqa: ANN001 - FuzzReport
        write_progress(
            f"\r  {done}/{args.n} inputs, {report.rate:.0f}/s, {report.failure_count} violation(s) "
        )

    report = fuzz(args.n, seed=args.seed, progress=progress)
    write_progress("\n")
    print(f"rollwalk fuzz (seed {args.seed}): {report.summary()}")
    for line in report.failures:
        print(f"  {line}")
    return 1 if report.failure_count else 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from rollwalk import reproduce as rp
    from rollwalk.loop import write_progress
    from rollwalk.sweep import parse_list

    if args.list:
        for claim in rp.CLAIMS:
            print(f"{claim.name:<13} {claim.where:<32} {claim.command('SIM')}")
        return 0
    claims = rp.select_claims(args.only)
    sims = parse_list(args.sims, "--sims", str, SIMULATORS)
    complete = len(claims) == len(rp.CLAIMS) and set(sims) == set(SIMULATORS)
    doc = args.doc if args.doc is not None else rp.default_doc(args.out, complete)
    words = ["rollwalk reproduce"]
    if args.only:
        words.append("--only " + " ".join(args.only))
    if args.sims != ",".join(SIMULATORS):
        words.append(f"--sims {args.sims}")
    rows = rp.reproduce(
        args.out,
        doc,
        claims,
        sims,
        strips=not args.no_strips,
        command=" ".join(words),
        progress=lambda text: write_progress(text + "\n"),
    )
    passed = sum(r.passed for r in rows)
    print(f"{passed} of {len(rows)} runs passed; {doc} (runs in {args.out}/)")
    return 0 if passed == len(rows) else 1


def _cmd_bench(args: argparse.Namespace) -> int:
    from rollwalk.bench import run_benchmarks

    if args.input is not None and args.compare is None:
        raise ConfigError("--input needs --compare OLD.json")
    old = _read_report(args.compare) if args.compare is not None else None
    if args.input is not None:
        print(_compare(old, _read_report(args.input), f"{args.compare}, {args.input}"))
        return 0
    from rollwalk.robot.spec import DEFAULT_ROBOT

    results = run_benchmarks(
        quick=args.quick,
        progress=not args.json,
        robot=args.robot if args.robot is not None else DEFAULT_ROBOT,
    )
    if old is not None and not args.json:
        print(_compare(old, results, str(args.compare)))
        return 0
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        from rollwalk.bench import format_table

        print(format_table(results))
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        code = _main(argv)
        sys.stdout.flush()  # a closed pipe shows here, not at exit (where Python would complain)
    except BrokenPipeError:
        # stdout's reader is gone (`rollwalk list | head -1`): the Python docs' recipe (library
        # signal, "Note on SIGPIPE"): point stdout at devnull so that the flush at exit is quiet,
        # and exit. A run's results are on disk already (written before anything is printed).
        # Always 141 (128 + SIGPIPE, what a shell reports for `yes | head -1`): whether the
        # error comes from a print or from this flush depends on buffering.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    return code


def _main(argv: list[str] | None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "list":
            return _cmd_list()
        if args.command == "robots":
            return _cmd_robots(args)
        if args.command == "run":
            return _cmd_run(args)
        if args.command == "bench":
            return _cmd_bench(args)
        if args.command == "fuzz":
            return _cmd_fuzz(args)
        if args.command == "diagnose":
            return _cmd_diagnose(args)
        if args.command == "tune":
            return _cmd_tune(args)
        if args.command == "sweep":
            return _cmd_sweep(args)
        if args.command == "robustness":
            return _cmd_robustness(args)
        if args.command == "teleop":
            return _cmd_teleop(args)
        if args.command == "reproduce":
            return _cmd_reproduce(args)
        parser.print_help()
        return 0
    except RollwalkError as exc:
        sys.stderr.write(f"rollwalk: error: {exc}\n")
        return 2
    except FileNotFoundError as exc:
        sys.stderr.write(f"rollwalk: error: {exc}\n")
        return 2
    except BrokenPipeError:
        raise  # stdout closed: main() exits quietly
    except KeyboardInterrupt:
        sys.stderr.write(
            "rollwalk: interrupted (a run's partial results are saved in its output directory)\n"
        )
        return 130
    except Exception as exc:  # noqa: BLE001 - a CLI user gets one line, the traceback goes to a file
        import tempfile
        import traceback

        fd, name = tempfile.mkstemp(prefix="rollwalk-error-", suffix=".log")
        path = Path(name)
        with open(fd, "w") as f:
            f.write(traceback.format_exc())
        sys.stderr.write(
            f"rollwalk: internal error: {type(exc).__name__}: {exc} (traceback in {path}; please report it)\n"
        )
        return 3


if __name__ == "__main__":
    sys.exit(main())
