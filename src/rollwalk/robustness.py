"""``rollwalk robustness``: the robustness envelope, measured and written as markdown.

One command runs every study below on the executor ``rollwalk sweep`` uses
(:func:`rollwalk.runs.make_executor`: a local process pool or Ray) and writes
``DIR/robustness.md`` (tables), ``DIR/<study>.png`` (heat maps: rows sim × case, columns the
varied value) and ``DIR/results.jsonl`` (one row per run, :func:`rollwalk.sweep.make_row`).
``--doc docs/robustness.md`` also replaces the part of that file between the markers
``<!-- envelope:begin -->`` and ``<!-- envelope:end -->`` with the same tables.

Studies (``--quick`` runs the subset of values marked ``quick``, one seed):

* push thresholds: the largest Δv [m/s] (0.1 s at the pelvis) with that push and every smaller
  one survived (no fall; a run may fail another criterion, e.g. a stand's CoM drift), sagittal
  ±x and lateral ±y, standing (pushed at 1 s), rolling at 1 and 3 m/s (at 5 s) and during
  continuous hybrid stepping (``hybrid-walk``, 2 s after it starts);
* model error ``mismatch.mass_scale``, ground ``friction``, ``timing.actuation_delay_s``
  (``rolling`` and ``hybrid-obstacle``), ``noise.scale``: pass rate and the scenario's metric;
* ``rolling-terrain`` (Perlin, 0.08 m) over seeds.
"""

from __future__ import annotations

import json
import math
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rollwalk.errors import ConfigError
from rollwalk.runs import RunSpec

BEGIN, END = "<!-- envelope:begin -->", "<!-- envelope:end -->"
PUSH_DIRECTIONS = {"+x": (1.0, 0.0), "-x": (-1.0, 0.0), "+y": (0.0, 1.0), "-y": (0.0, -1.0)}


@dataclass(frozen=True)
class Study:
    """One table of the envelope: ``scenario`` with ``overrides``, ``key`` over ``values``
    (``quick``: the subset ``--quick`` runs); ``cases`` label rows (a push direction each, for
    ``kind = "threshold"``)."""

    name: str
    title: str
    scenario: str
    overrides: tuple[str, ...]
    key: str
    values: tuple[float, ...]
    quick: tuple[float, ...]
    kind: str = "grid"  # "threshold" (push: largest Δv survived) or "grid" (pass rate, metric)
    cases: tuple[str, ...] = ("",)
    metric: str = "speed_error"
    seeds: tuple[int, ...] = (0, 1, 2)
    quick_seeds: tuple[int, ...] = (0,)
    also: tuple[str, ...] = ()  # more keys set to the same value (the delay the controller is told)


def _pushes(
    name: str, title: str, scenario: str, overrides: tuple[str, ...], quick: tuple[float, ...]
) -> Study:
    values = tuple(round(0.1 * k, 2) for k in range(1, 16))  # 0.1 … 1.5 m/s
    return Study(
        name, title, scenario, overrides, "push.delta_v", values, quick, "threshold", tuple(PUSH_DIRECTIONS)
    )


STUDIES: tuple[Study, ...] = (
    _pushes(
        "push_stand", "push standing", "stand", ("push.time_s=1", "duration_s=3.5"), (0.3, 0.35, 0.4, 0.5)
    ),
    _pushes(
        "push_rolling_1",
        "push rolling at 1 m/s",
        "rolling",
        ("push.time_s=5", "duration_s=7"),
        (0.3, 0.4, 0.5, 0.6, 0.8),
    ),
    _pushes(
        "push_rolling_3",
        "push rolling at 3 m/s",
        "rolling",
        ("command.speed=3", "push.time_s=5", "duration_s=7"),
        (),
    ),
    _pushes("push_hybrid", "push during hybrid stepping", "hybrid-walk", ("push.time_s=HYBRID+2",), ()),
    Study(
        "mass",
        "every link mass × (controller not told), rolling 1 m/s",
        "rolling",
        (),
        "mismatch.mass_scale",
        (0.7, 0.8, 0.9, 1.1, 1.2, 1.3),
        (0.8, 1.2),
    ),
    Study(
        "friction",
        "ground friction μ, rolling 1 m/s",
        "rolling",
        (),
        "friction",
        (0.3, 0.45, 0.6, 0.8, 1.0, 1.2),
        (0.3,),
    ),
    Study(
        "delay_rolling",
        "actuation delay [s], rolling 1 m/s",
        "rolling",
        (),
        "timing.actuation_delay_s",
        (0.0, 0.004, 0.008, 0.016),
        (0.008, 0.016),
    ),
    Study(
        "delay_obstacle",
        "actuation delay [s], hybrid-obstacle",
        "hybrid-obstacle",
        (),
        "timing.actuation_delay_s",
        (0.0, 0.004, 0.008, 0.016),
        (),
    ),
    Study(
        "delay_rolling_told",
        "actuation delay [s] the controller is told of (timing.delay_compensation_s), rolling 1 m/s",
        "rolling",
        (),
        "timing.actuation_delay_s",
        (0.004, 0.008, 0.016, 0.032),
        (0.016,),
        also=("timing.delay_compensation_s",),
    ),
    Study(
        "delay_obstacle_told",
        "actuation delay [s] the controller is told of (timing.delay_compensation_s), hybrid-obstacle",
        "hybrid-obstacle",
        (),
        "timing.actuation_delay_s",
        (0.004, 0.008, 0.016),
        (0.008, 0.016),
        also=("timing.delay_compensation_s",),
    ),
    Study(
        "noise",
        "sensor noise × (noise.scale), rolling 1 m/s",
        "rolling",
        (),
        "noise.scale",
        (1.0, 3.0, 10.0),
        (10.0,),
    ),
    Study(
        "terrain",
        "Perlin terrain 0.08 m (rolling-terrain), by seed",
        "rolling-terrain",
        ("terrain.max_height=0.08",),
        "terrain.max_height",
        (0.08,),
        (),
        seeds=tuple(range(50)),
        metric="mean_speed",
    ),
)


@dataclass
class StudyResult:
    study: Study
    rows: list[dict[str, Any]] = field(default_factory=list)


def _base_config(study: Study, extra: Sequence[str] = ()) -> tuple[Any, Any]:
    from rollwalk.config import apply_overrides
    from rollwalk.scenarios import get_scenario

    scenario = get_scenario(study.scenario)
    config = scenario.defaults()
    overrides = []
    for text in study.overrides:
        if text.startswith("push.time_s=HYBRID+"):
            from rollwalk.scenarios.hybrid_walk import stepping_start_s

            prepared = scenario.prepare(config)
            text = f"push.time_s={stepping_start_s(prepared) + float(text.split('+')[1]):g}"
        overrides.append(text)
    apply_overrides(config, [*overrides, *extra])
    prepared = scenario.prepare(config)
    if "duration_s" not in " ".join(study.overrides):
        prepared.duration_s = None  # each run its own default (follows the command)
    return scenario, prepared


def _specs(study: Study, values: Sequence[float], sims: Sequence[str], seeds: Sequence[int]) -> list[RunSpec]:
    specs = []
    for case in study.cases:
        for value in values:
            if study.kind == "threshold":
                ux, uy = PUSH_DIRECTIONS[case]
                point = {study.key: f"{ux * value:g},{uy * value:g},0"}
            else:
                point = {key: value for key in (study.key, *study.also)}
            for sim in sims:
                for seed in seeds:
                    specs.append(RunSpec(len(specs), {**point, "_case": case, "_value": value}, sim, seed))
    return specs


def run_study(
    study: Study,
    quick: bool,
    sims: Sequence[str],
    workers: int,
    backend: str,
    out: Path,
    stream: Any = None,
    extra: Sequence[str] = (),
) -> StudyResult:
    """Every run of ``study`` (``quick``: its subset), with the ``extra`` overrides (``--set``)
    on top of the study's own; rows appended to ``out/results.jsonl``."""
    from rollwalk.runs import make_executor
    from rollwalk.sweep import make_row

    values = study.quick if quick else study.values
    seeds = study.quick_seeds if quick else study.seeds
    result = StudyResult(study)
    if not values:
        return result
    scenario, config = _base_config(study, extra)
    specs = _specs(study, values, sims, seeds)
    labels = {s.index: (s.values["_case"], s.values["_value"]) for s in specs}
    clean = [
        RunSpec(s.index, {k: v for k, v in s.values.items() if not k.startswith("_")}, s.sim, s.seed)
        for s in specs
    ]
    executor = make_executor(scenario, config, min(workers, len(clean)), backend)
    try:
        with open(out / "results.jsonl", "a") as f:
            for outcome in executor.run(clean):
                row = make_row(outcome, study.metric)
                case, value = labels[outcome.spec.index]
                row.update(study=study.name, case=case, value=value)
                result.rows.append(row)
                f.write(json.dumps(row) + "\n")
                f.flush()
                if stream is not None:
                    fell = "fell" if row.get("fell") else ("passed" if row["success"] else "failed")
                    stream.write(f"  {study.name} {case} {value:g} {row['sim']} seed {row['seed']}: {fell}\n")
                    stream.flush()
    finally:
        executor.close()
    return result


def threshold(rows: Sequence[dict[str, Any]]) -> tuple[float, float | None]:
    """(largest Δv with it and every smaller one survived, smallest Δv that fell) [m/s]; 0 if
    the smallest fell, None if none fell. A run survives when it did not fall and raised nothing."""
    by_value: dict[float, bool] = {}
    for r in rows:
        ok = not r.get("fell") and not r.get("error")
        by_value[r["value"]] = by_value.get(r["value"], True) and ok
    best, first_fall = 0.0, None
    for value in sorted(by_value):
        if not by_value[value]:
            first_fall = value
            break
        best = value
    return best, first_fall


def markdown(
    results: Sequence[StudyResult], sims: Sequence[str], quick: bool, command: str, images: str = ""
) -> str:
    """The envelope as markdown tables (one per study with runs), each with its heat map
    (``images``: the maps' folder relative to the markdown file, "" or ending in "/")."""
    lines = [
        f"Generated by `{command}`"
        + (" (the `--quick` subset: only the values listed were run)." if quick else "."),
        'A push is 0.1 s at the pelvis; "survived" is no fall (a run may still fail another '
        "criterion). Threshold cells: largest Δv survived with every smaller value tried / "
        "smallest that fell (— none fell; values tried in brackets).",
        "",
    ]
    for res in results:
        st = res.study
        if not res.rows:
            continue
        lines.append(f"### {st.title}")
        lines.append("")
        if st.kind == "threshold":
            lines.append("| direction | " + " | ".join(sims) + " |")
            lines.append("| --- |" + " --- |" * len(sims))
            for case in st.cases:
                cells = []
                for sim in sims:
                    rows = [r for r in res.rows if r["case"] == case and r["sim"] == sim]
                    if not rows:
                        cells.append("")
                        continue
                    best, fall = threshold(rows)
                    tried = ", ".join(f"{v:g}" for v in sorted({r["value"] for r in rows}))
                    cells.append(f"{best:g} / {'—' if fall is None else f'{fall:g}'} [{tried}]")
                lines.append(f"| {case} | " + " | ".join(cells) + " |")
        else:
            lines.append(
                f"| {st.key} | " + " | ".join(f"{s}: pass rate, mean {st.metric}" for s in sims) + " |"
            )
            lines.append("| --- |" + " --- |" * len(sims))
            for value in sorted({r["value"] for r in res.rows}):
                cells = []
                for sim in sims:
                    rows = [r for r in res.rows if r["value"] == value and r["sim"] == sim]
                    if not rows:
                        cells.append("")
                        continue
                    passed = sum(bool(r["success"]) for r in rows)
                    vals = [r.get(st.metric) for r in rows if isinstance(r.get(st.metric), (int, float))]
                    mean = f"{sum(vals) / len(vals):.3f}" if vals else "n/a"
                    fell = sum(bool(r.get("fell")) for r in rows)
                    cells.append(f"{passed}/{len(rows)}, {mean}" + (f" ({fell} fell)" if fell else ""))
                lines.append(f"| {value:g} | " + " | ".join(cells) + " |")
        lines.append("")
        lines.append(f"![{st.name}]({images}{st.name}.png)")
        lines.append("")
    return "\n".join(lines)


def heat_map(res: StudyResult, sims: Sequence[str], out: Path) -> Path | None:
    """``out/<study>.png``: rows sim × case, columns the value; colour the survival (threshold)
    or pass rate (grid) over seeds."""
    if not res.rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    st = res.study
    values = sorted({r["value"] for r in res.rows})
    labels = [(sim, case) for sim in sims for case in st.cases]
    grid = np.full((len(labels), len(values)), math.nan)
    for i, (sim, case) in enumerate(labels):
        for j, value in enumerate(values):
            rows = [r for r in res.rows if r["sim"] == sim and r["case"] == case and r["value"] == value]
            if rows:
                ok = [
                    (not r.get("fell") and not r.get("error"))
                    if st.kind == "threshold"
                    else bool(r["success"])
                    for r in rows
                ]
                grid[i, j] = sum(ok) / len(ok)
    fig, ax = plt.subplots(figsize=(1.2 + 0.7 * len(values), 1.0 + 0.35 * len(labels)))
    im = ax.imshow(grid, aspect="auto", cmap="RdYlGn", vmin=0.0, vmax=1.0)
    ax.set_xticks(range(len(values)), [f"{v:g}" for v in values])
    ax.set_yticks(range(len(labels)), [f"{s} {c}".strip() for s, c in labels])
    ax.set_xlabel("Δv [m/s]" if st.kind == "threshold" else st.key)
    ax.set_title(st.title + (": survived" if st.kind == "threshold" else ": pass rate"), fontsize=9)
    fig.colorbar(im, ax=ax)
    fig.tight_layout()
    path = out / f"{st.name}.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def replace_section(doc: Path, text: str) -> None:
    """Put ``text`` between the envelope markers of ``doc`` (ConfigError: no markers)."""
    try:
        content = doc.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read {doc}: {exc.strerror or exc}") from None
    pattern = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)
    if not pattern.search(content):
        raise ConfigError(f"{doc} has no {BEGIN} … {END} section to replace")
    doc.write_text(pattern.sub(lambda _: f"{BEGIN}\n{text}\n{END}", content))


def select(names: str | None) -> list[Study]:
    """The studies named (comma-separated; None: all)."""
    if names is None:
        return list(STUDIES)
    known = {s.name: s for s in STUDIES}
    chosen = [n.strip() for n in names.split(",") if n.strip()]
    unknown = [n for n in chosen if n not in known]
    if unknown or not chosen:
        raise ConfigError(f"--studies: unknown {unknown or names!r}; choose from {', '.join(known)}")
    return [known[n] for n in chosen]


def load_results(path: Path, studies: Sequence[Study]) -> list[StudyResult]:
    """The rows of a previous run's ``results.jsonl``, by study (those of ``studies``)."""
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror or exc}") from None
    results = {st.name: StudyResult(st) for st in studies}
    for line in lines:
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            raise ConfigError(f"{path}: not a results.jsonl of rollwalk robustness") from None
        if isinstance(row, dict) and row.get("study") in results:
            results[row["study"]].rows.append(row)
    return list(results.values())


def main(
    out: Path,
    quick: bool,
    sims: Sequence[str],
    workers: int,
    backend: str,
    studies: list[Study],
    doc: Path | None,
    command: str,
    extra: Sequence[str] = (),
    rows_from: Path | None = None,
) -> str:
    """Run ``studies`` (or, with ``rows_from``, take their rows from that ``results.jsonl``),
    write the outputs in ``out`` (and ``doc``'s section, its heat maps in the folder
    ``<doc stem>-envelope`` beside it); returns the markdown."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        if rows_from is None:
            (out / "results.jsonl").unlink(missing_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot write to {out}: {exc.strerror or exc}") from None
    if rows_from is not None:
        results = load_results(rows_from, studies)
    else:
        results = []
        for study in studies:
            sys.stderr.write(f"rollwalk robustness: {study.name}\n")
            results.append(run_study(study, quick, sims, workers, backend, out, sys.stderr, extra))
    for res in results:
        heat_map(res, sims, out)
    text = markdown(results, sims, quick, command)
    (out / "robustness.md").write_text(text + "\n")
    if doc is not None:
        images = doc.parent / f"{doc.stem}-envelope"
        images.mkdir(parents=True, exist_ok=True)
        for res in results:
            heat_map(res, sims, images)
        replace_section(doc, markdown(results, sims, quick, command, f"{images.name}/"))
    return text
