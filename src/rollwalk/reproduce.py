"""``rollwalk reproduce``: run each claim of the paper's Section V and write REPRODUCING.md.

Each :class:`Claim` is one statement of Section V (rolling Fig. 6–7, the blind Perlin terrain,
the box Fig. 8, the barrier Fig. 9, walking Fig. 10, continuous hybrid locomotion, and the
trench the paper names but does not show), the one ``rollwalk run`` command that shows it and
the figures that measure it, read from that run's ``metrics.json`` (and, for the setup the
paper states — weights, sizes — from its ``config.json``). :func:`reproduce` runs every claim
× simulator one after the other through :func:`rollwalk.loop.run_scenario` (the runner of
``rollwalk run``; one run at a time, so a shared machine's timing stays what it is), copies
the MuJoCo snapshot strips to ``docs/images/reproducing/`` and rewrites the document after
each run (an interrupted reproduction leaves the runs done). :func:`render_document` turns the
rows into Markdown and is pure (tested on made-up rows).

"Pass" is the scenario's own verdict (``metrics.json`` ``success``: its criteria, computed
from the log); a failed or crashed run is written as such, with its reasons.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import shutil
import subprocess
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rollwalk.constants import SIMULATORS
from rollwalk.errors import ConfigError

STRIP_SIM = "mujoco"  # the strips come from MuJoCo's renderer (PyBullet's TinyRenderer: figures only)
IMAGES_DIR = Path("docs") / "images" / "reproducing"  # relative to the document's folder


@dataclass(frozen=True)
class Figure:
    """One measured figure: ``key`` in the run's metrics.json (or, with ``source="config"``, a
    dotted key of its config.json), shown as ``label`` with ``fmt`` after multiplying by
    ``scale`` (e.g. 1000 for m/s → mm/s)."""

    key: str
    label: str
    fmt: str = "{:.2f}"
    scale: float = 1.0
    source: str = "metrics"

    def format(self, metrics: Mapping[str, Any], config: Mapping[str, Any]) -> str:
        value = _dotted(config, self.key) if self.source == "config" else metrics.get(self.key)
        if value is None:
            return f"{self.label} —"
        if isinstance(value, bool):
            return f"{self.label} {'yes' if value else 'no'}"
        if isinstance(value, (list, tuple)):
            return f"{self.label} ({', '.join(f'{v:g}' for v in value)})"
        if isinstance(value, (int, float)):
            value = value * self.scale
            if self.fmt.endswith(":d}") and float(value).is_integer():  # counts may come back as floats
                value = int(value)
            try:
                return f"{self.label} {self.fmt.format(value)}"
            except (TypeError, ValueError):  # a value of another type than the format's: shown as it is
                return f"{self.label} {value:g}"
        return f"{self.label} {value}"


@dataclass(frozen=True)
class Claim:
    """A claim of Section V and the run that shows it."""

    name: str  # --only NAME
    where: str  # the paper's section and figure
    paper: str  # what the paper states
    scenario: str
    overrides: tuple[str, ...] = ()  # --set KEY=VALUE of the command
    figures: tuple[Figure, ...] = ()
    view: str = "iso"  # the strip's camera (video.view): "front"/"rear" for the lateral motions
    span: str = "first-steps"  # the strip's moments (video.snapshot_span)
    note: str = ""  # what differs from the paper's setup, said once

    def command(self, sim: str) -> str:
        """The ``rollwalk run`` command line of this claim in ``sim``."""
        sets = "".join(f" --set {o}" for o in self.overrides)
        return f"rollwalk run {self.scenario} --sim {sim}{sets}"


_SPEED_FIGURES = (
    Figure("rise_time_s", "90 % rise", "{:.2f} s"),
    Figure("speed_error", "steady error", "{:.1f} mm/s", 1000.0),
)

CLAIMS: tuple[Claim, ...] = (
    Claim(
        "rolling",
        "V-A, Fig. 6 top, Fig. 7",
        "From zero velocity the robot accelerates to v* = 1.0 m/s, with Q = diag(1, 1e4, 1, 1e3) and "
        "R = 10 tuned to be aggressive (the legs almost fully extend); Fig. 7 is the CoM velocity.",
        "rolling",
        figures=(
            Figure("planner.lqr_q", "Q", source="config"),
            Figure("planner.lqr_r", "R", "{:g}", source="config"),
            *_SPEED_FIGURES,
            Figure("mean_speed", "mean speed", "{:.3f} m/s"),
        ),
        view="side",
        span="start",
        note="the command rises at command.ramp_acceleration (2 m/s²); the paper's step is the next row",
    ),
    Claim(
        "rolling-step",
        "V-A, Fig. 7",
        "The same motion with the command a step from 0 to 1.0 m/s (Fig. 7's dashed line).",
        "rolling",
        overrides=("command.ramp_acceleration=0",),
        figures=(
            *_SPEED_FIGURES,
            Figure("fell", "fell"),
            Figure("fall_time_s", "fall at", "{:.2f} s"),
        ),
        view="side",
        span="start",
    ),
    Claim(
        "terrain",
        "V-A, Fig. 6 bottom",
        "The same motion over uneven terrain from Perlin noise, maximum height 0.08 m; the robot has no "
        "knowledge of the terrain and still traverses it.",
        "rolling-terrain",
        figures=(
            Figure("terrain.max_height", "Perlin max height", "{:.2f} m", source="config"),
            Figure("mean_speed", "mean speed", "{:.3f} m/s"),
            Figure("speed_error", "steady error", "{:.0f} mm/s", 1000.0),
            Figure("max_tilt_rad", "max tilt", "{:.3f} rad"),
            Figure("fell", "fell"),
        ),
        note="blind: the planner and the WBC assume flat ground, the estimator sees only IMU and encoders",
    ),
    Claim(
        "box",
        "V-C, Fig. 8",
        "At about 4.5 m/s one wheel steps over a 0.5 × 0.5 × 0.08 m box (as high as the wheel radius) "
        "that blocks half of the robot, while the other wheel keeps rolling.",
        "hybrid-obstacle",
        figures=(
            Figure("command.speed", "v*", "{:.1f} m/s", source="config"),
            Figure("obstacle.height", "box height", "{:.2f} m", source="config"),
            Figure("min_speed_after_reaching", "min speed after reaching v*", "{:.2f} m/s"),
            Figure("obstacle_contacts", "box contacts", "{:d}"),
            Figure("steps", "steps", "{:d}"),
        ),
    ),
    Claim(
        "barrier",
        "V-C, Fig. 9",
        "A much higher barrier ahead: instead of steering around it, the robot steps aside while "
        "rolling forward.",
        "hybrid-barrier",
        figures=(
            Figure("lateral_shift", "lateral shift", "{:+.2f} m"),
            Figure("shift_duration_s", "shift took", "{:.2f} s"),
            Figure("max_abs_yaw_rad", "max |yaw|", "{:.2f} rad"),
            Figure("obstacle_contacts", "wall contacts", "{:d}"),
            Figure("steps", "steps", "{:d}"),
        ),
        view="rear",  # from ahead, the wall comes between the camera and the robot
        span="all-steps",
    ),
    Claim(
        "walking",
        "V-B, Fig. 10",
        "Walking on the wheels as point feet (wheels not rotating), single support only, balanced in "
        "both directions by two under-actuated LIPMs; in place, both desired velocities zero.",
        "walking",
        figures=(
            Figure("steps", "steps", "{:d}"),
            Figure("walk_path_drift", "CoM drift", "{:.3f} m"),
            Figure("max_wheel_rotation_rad", "wheels turned ≤", "{:.3f} rad"),
            Figure("fell", "fell"),
        ),
        view="front",
    ),
    Claim(
        "hybrid",
        "V-C (Fig. 3's contact sequence)",
        "Hybrid locomotion: the walking contact sequence while the stance wheel rolls forward and "
        "pushes the robot sideways, the swing wheel tracking its centre's trajectory.",
        "hybrid-walk",
        figures=(
            Figure("steps", "steps", "{:d}"),
            Figure("hybrid_mean_forward_speed", "forward", "{:.2f} m/s"),
            Figure("hybrid_mean_lateral_speed", "lateral", "{:+.3f} m/s"),
            Figure("max_heading_error_rad", "max |yaw|", "{:.2f} rad"),
            Figure("fell", "fell"),
        ),
        view="front",
        note="the paper shows this mode only inside the box and barrier scenarios; here it runs on its own",
    ),
    Claim(
        "trench",
        "V-C, last paragraph",
        "Not demonstrated in the paper (named as possible): a wheel steps over a small trench.",
        "hybrid-trench",
        figures=(
            Figure("trench.width", "trench", "{:.2f} m", source="config"),
            Figure("command.speed", "v*", "{:.1f} m/s", source="config"),
            Figure("trench_drops", "wheel drops", "{:d}"),
            Figure("min_speed_after_reaching", "min speed after reaching v*", "{:.2f} m/s"),
        ),
    ),
)


def claim_names() -> list[str]:
    return [c.name for c in CLAIMS]


def select_claims(only: Sequence[str] | None) -> list[Claim]:
    """The claims named in ``only`` (all when empty), in the document's order; ConfigError
    names an unknown one."""
    if not only:
        return list(CLAIMS)
    unknown = sorted(set(only) - set(claim_names()))
    if unknown:
        raise ConfigError(f"unknown claim {', '.join(unknown)}; choose from {', '.join(claim_names())}")
    return [c for c in CLAIMS if c.name in only]


@dataclass
class Row:
    """One run of a claim: the figures' sources and the verdict."""

    claim: str
    sim: str
    metrics: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    error: str | None = None  # "Type: message" when the run raised
    strip: str | None = None  # the strip's path relative to the document

    @property
    def passed(self) -> bool:
        return self.error is None and bool(self.metrics.get("success"))


def machine_facts() -> dict[str, str]:
    """What ran the reproduction: CPU, cores, OS, Python and the simulators' versions, the
    rollwalk version and (in a git checkout) its commit."""
    import importlib.metadata as md

    from rollwalk import __version__

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = []
    for pkg in ("mujoco", "pybullet", "pin", "daqp"):
        try:
            versions.append(f"{pkg} {md.version(pkg)}")
        except md.PackageNotFoundError:
            pass
    facts = {
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}",
        "software": f"rollwalk {__version__}, Python {platform.python_version()}, " + ", ".join(versions),
    }
    try:
        commit = subprocess.run(
            ["git", "-C", str(Path(__file__).parent), "describe", "--always", "--dirty"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
        if commit:
            facts["commit"] = commit
    except (OSError, subprocess.SubprocessError):
        pass
    return facts


def _dotted(tree: Mapping[str, Any], key: str) -> Any:
    node: Any = tree
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def _cell(row: Row | None, claim: Claim) -> str:
    if row is None:
        return "not run"
    if row.error is not None:
        return f"**ERROR** {row.error}"
    figures = "; ".join(f.format(row.metrics, row.config) for f in claim.figures)
    return figures


def _verdict(row: Row | None) -> str:
    if row is None:
        return "—"
    if row.error is not None:
        return "**ERROR**"
    return "pass" if row.passed else "**FAIL**"


def _md(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_document(
    rows: Iterable[Row],
    facts: Mapping[str, str],
    claims: Sequence[Claim] = CLAIMS,
    sims: Sequence[str] = SIMULATORS,
    command: str = "rollwalk reproduce",
    complete: bool = True,
) -> str:
    """REPRODUCING.md from the runs' rows (pure: no simulation, no files). ``complete``: every
    claim in every simulator was run (else the document says it is partial)."""
    by_key = {(r.claim, r.sim): r for r in rows}
    done = list(by_key.values())
    passed = sum(r.passed for r in done)
    lines = [
        "# Reproducing the paper's Section V",
        "",
        f"Generated by `{command}` on {facts.get('date', '?')} — every figure below is read from the "
        "`metrics.json` (and the setup from the `config.json`) of the run whose command is shown; "
        "nothing is typed in by hand. Regenerate it with `rollwalk reproduce` (all claims, both "
        "simulators, one run at a time).",
        "",
        f"- machine: {facts.get('machine', '?')}",
        f"- software: {facts.get('software', '?')}"
        + (f", commit `{facts['commit']}`" if "commit" in facts else ""),
        "- every run: noise seed 0, the estimated state (IMU + wheel odometry), the same controller and "
        "gains in both simulators; **pass** is the scenario's own criteria computed from the log "
        "(`docs/scenarios.md`), a failure is written as one, with its reasons",
        f"- **{passed} of {len(done)} runs pass**",
        "",
    ]
    if not complete:
        lines += [
            "> **Partial reproduction**: not every claim was run in every simulator (rows marked "
            '"not run"); run `rollwalk reproduce` for the full document.',
            "",
        ]
    header = (
        "| claim | paper | command | "
        + " | ".join(f"{s}" for s in sims)
        + " | "
        + " | ".join(f"{s} verdict" for s in sims)
        + " |"
    )
    lines += [header, "|" + "---|" * (3 + 2 * len(sims))]
    for c in claims:
        cells = [_md(_cell(by_key.get((c.name, s)), c)) for s in sims]
        verdicts = [_verdict(by_key.get((c.name, s))) for s in sims]
        cmd = f"`{c.command('SIM')}`"
        lines.append(f"| {c.name} | {c.where} | {cmd} | " + " | ".join(cells + verdicts) + " |")
    lines += ["", "`SIM` is `mujoco` or `pybullet`.", ""]
    for c in claims:
        lines += [f"## {c.name} — {c.where}", "", f"Paper: {c.paper}", ""]
        if c.note:
            lines += [f"Here: {c.note}.", ""]
        for s in sims:
            row = by_key.get((c.name, s))
            lines.append(f"- `{c.command(s)}`: {_verdict(row)} — {_cell(row, c)}")
            if row is not None and row.error is None and not row.passed:
                reasons = row.metrics.get("failure_reasons") or ["(no reason given)"]
                lines.append(f"  - failed: {'; '.join(str(r) for r in reasons)}")
            if row is not None and row.error is None:
                wall = row.metrics.get("wall_time_s")
                if isinstance(wall, (int, float)):
                    lines.append(
                        f"  - {row.metrics.get('duration_s', 0):.1f} s simulated in {wall:.0f} s wall time"
                    )
        strip = next(
            (by_key[(c.name, s)].strip for s in sims if (c.name, s) in by_key and by_key[(c.name, s)].strip),
            None,
        )
        lines.append("")
        if strip:
            view = {
                "front": "front view, looking back along −x",
                "rear": "rear view, looking along +x",
                "side": "side view",
            }.get(c.view, "three-quarter view")
            lines += [f"![{c.name} snapshots ({STRIP_SIM}, {view})]({strip})", ""]
            how = f"--set video.snapshots=true --set video.view={c.view} --set video.snapshot_span={c.span}"
            lines += [f"Snapshots: {STRIP_SIM}, {view} (`{how}`).", ""]
    lines += [
        "## Notes",
        "",
        f"- The snapshot strips are rendered by {STRIP_SIM} only; the PyBullet runs give their figures, "
        "not strips.",
        "- One seed per claim and simulator: the spread over seeds, speeds and placements is in the "
        "README's status table and `docs/scenarios.md` (`rollwalk sweep`).",
        "",
    ]
    return "\n".join(lines)


def reproduce(
    out: Path,
    doc: Path,
    claims: Sequence[Claim],
    sims: Sequence[str],
    strips: bool = True,
    command: str = "rollwalk reproduce",
    progress: Callable[[str], None] | None = None,
) -> list[Row]:
    """Run each claim in each simulator (one run at a time; run directories under ``out``),
    copy the MuJoCo strips next to ``doc`` (``docs/images/reproducing/NAME.png``) and write
    ``doc`` after every run. Returns the rows."""
    from rollwalk.config import apply_overrides
    from rollwalk.loop import run_scenario
    from rollwalk.scenarios import get_scenario

    facts = machine_facts()
    complete = len(claims) == len(CLAIMS) and set(sims) == set(SIMULATORS)
    images = doc.parent / IMAGES_DIR
    rows: list[Row] = []
    for path in (out / "rows.json", doc):  # unwritable outputs fail before the first run, not after it
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text("")
        except OSError as exc:
            raise ConfigError(f"cannot write {path}: {exc.strerror or exc}") from None
    for claim in claims:
        scenario = get_scenario(claim.scenario)
        for sim in sims:
            run_dir = out / claim.name / sim
            config = scenario.defaults()
            strip = strips and sim == STRIP_SIM
            sets = [*claim.overrides, f"sim={sim}", "seed=0", "noise.seed=0"]
            if strip:
                sets += [
                    "video.snapshots=true",
                    f"video.view={claim.view}",
                    f"video.snapshot_span={claim.span}",
                ]
            if progress:
                progress(f"{claim.name}: {claim.command(sim)}")
            row = Row(claim.name, sim)
            try:
                apply_overrides(config, sets)
                run_scenario(scenario, config, out_dir=run_dir)
                row.metrics = json.loads((run_dir / "metrics.json").read_text())
                row.config = json.loads((run_dir / "config.json").read_text())
                png = run_dir / "plots" / "snapshots.png"
                if strip and png.exists():
                    images.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(png, images / f"{claim.name}.png")
                    row.strip = (IMAGES_DIR / f"{claim.name}.png").as_posix()
            except KeyboardInterrupt:
                raise
            except Exception as exc:  # noqa: BLE001 - a run that raises is a failed row, stated
                row.error = f"{type(exc).__name__}: {exc}"
            rows.append(row)
            (out / "rows.json").write_text(json.dumps([r.__dict__ for r in rows], indent=1, default=str))
            doc.write_text(render_document(rows, facts, claims, sims, command, complete))
            if progress:
                took = row.metrics.get("wall_time_s")
                took = f" in {took:.0f} s" if isinstance(took, (int, float)) else ""
                progress(f"  {_verdict(row).strip('*')}{took}")
    return rows


def default_doc(out: Path, complete: bool) -> Path:
    """REPRODUCING.md in the current folder (the repo root) for a full reproduction; inside
    ``out`` for a partial one (so ``--only`` never overwrites the full document)."""
    return Path("REPRODUCING.md") if complete else out / "REPRODUCING.md"
