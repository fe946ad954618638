"""``rollwalk sweep``: the cartesian product of closed-loop runs, on a local process pool.

``--grid KEY=V1,V2,…`` (repeatable) × ``--seeds`` × ``--sims``: each run is the scenario's
defaults, the ``--set`` overrides, then the grid point, ``seed=S`` and ``noise.seed=S``, run in
closed loop without files (:func:`rollwalk.runs.run_config`, the function ``rollwalk tune``
uses). Every run is one row: appended to ``results.jsonl`` as it finishes, and, at the end (or
at a Ctrl-C), all rows in grid order in ``results.csv``, a summary table (per grid point: the
pass rate over seeds × sims and the mean of one metric) and plots of both over the first two
grid axes.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rollwalk.config import get_value, set_value
from rollwalk.errors import ConfigError
from rollwalk.runs import Outcome, RunSpec

# the metrics copied into each row (when the run has them), after the grid values, sim and seed
ROW_METRICS = (
    "success",
    "fell",
    "fall_reason",
    "duration_s",
    "wall_time_s",
    "real_time_factor",
    "speed_error",
    "mean_speed",
    "com_drift",
    "max_tilt_rad",
    "qp_failures",
    "steps",
)
# copied only when the run has them (the obstacle scenarios' own figures)
OPTIONAL_ROW_METRICS = (
    "obstacle_contacts",
    "obstacle_abort_reason",
    "obstacle_gap_min",
    "hybrid_window_speed",
    "hybrid_swing_duration_s",
    "min_speed_after_reaching",
)
RESERVED_KEYS = ("sim", "seed", "noise.seed", "scenario")


@dataclass(frozen=True)
class GridAxis:
    """One ``--grid KEY=V1,V2,…``: the key and its values (parsed by the key's type)."""

    key: str
    values: tuple[Any, ...]

    @classmethod
    def parse(cls, text: str, config: Any) -> GridAxis:
        key, sep, spec = text.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"--grid {text!r}: expected KEY=V1,V2,...")
        if key in RESERVED_KEYS:
            raise ConfigError(f"--grid {text!r}: {key} is set by --seeds/--sims, not by --grid")
        raw = [v.strip() for v in spec.split(",")]
        if not spec.strip() or any(not v for v in raw):
            raise ConfigError(f"--grid {text!r}: empty value (expected KEY=V1,V2,...)")
        try:
            get_value(config, key)
        except ConfigError:
            raise ConfigError(f"--grid {text!r}: unknown config key {key!r}") from None
        values = []
        for v in raw:
            trial = _copy(config)
            set_value(trial, key, v)  # the key's type parses it (ConfigError says why not)
            values.append(get_value(trial, key))
        if len(set(map(repr, values))) != len(values):
            raise ConfigError(f"--grid {text!r}: a value is repeated")
        return cls(key, tuple(values))


def _copy(config: Any) -> Any:
    import copy

    return copy.deepcopy(config)


def parse_grid(texts: Iterable[str], config: Any, scenario: Any = None) -> list[GridAxis]:
    """The axes; every grid point is validated on ``config`` (``scenario.prepare``)."""
    axes = [GridAxis.parse(t, config) for t in texts]
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"--grid: a key is given twice ({', '.join(keys)})")
    if scenario is not None:
        for point in grid_points(axes):
            trial = _copy(config)
            for k, v in point.items():
                set_value(trial, k, v)
            try:
                scenario.prepare(trial)
            except ConfigError as exc:
                where = ", ".join(f"{k}={v}" for k, v in point.items())
                raise ConfigError(f"--grid point {where}: {exc}") from None
    return axes


def parse_list(text: str, option: str, kind: type = str, choices: Sequence[str] | None = None) -> list:
    items = [x.strip() for x in text.split(",")]
    if not text.strip() or any(not x for x in items):
        raise ConfigError(f"{option} {text!r}: expected comma-separated values, none empty")
    try:
        values = [kind(x) for x in items]
    except ValueError:
        raise ConfigError(f"{option} {text!r}: expected comma-separated integers") from None
    if choices is not None and any(v not in choices for v in values):
        raise ConfigError(f"{option} {text!r}: choose from {', '.join(choices)}")
    if kind is int and any(v < 0 for v in values):
        raise ConfigError(f"{option} {text!r}: seeds must be ≥ 0")
    if len(set(values)) != len(values):
        raise ConfigError(f"{option} {text!r}: a value is repeated")
    return values


def grid_points(axes: Sequence[GridAxis]) -> list[dict[str, Any]]:
    return [
        dict(zip([a.key for a in axes], combo, strict=True))
        for combo in itertools.product(*(a.values for a in axes))
    ]


def product(axes: Sequence[GridAxis], seeds: Sequence[int], sims: Sequence[str]) -> list[RunSpec]:
    """Every (grid point, sim, seed), grid-major, numbered in that order."""
    specs = []
    for point in grid_points(axes):
        for sim in sims:
            for seed in seeds:
                specs.append(RunSpec(len(specs), point, sim, seed))
    return specs


def default_metric(config: Any) -> str:
    """``speed_error`` when the scenario commands a speed, else ``com_drift``."""
    return "speed_error" if config.command.speed or config.command.lateral_speed else "com_drift"


def _scalar(value: Any) -> Any:
    if isinstance(value, bool) or value is None or isinstance(value, (int, str)):
        return value
    try:
        return float(value)
    except (TypeError, ValueError):
        return str(value)


def make_row(outcome: Outcome, metric: str) -> dict[str, Any]:
    """The JSONL/CSV row of one run: the grid values, sim, seed, then the main metrics, the
    failure reasons and the error (a run that raised: success false, the error)."""
    spec, m = outcome.spec, outcome.metrics
    row: dict[str, Any] = {"run": spec.index, **dict(spec.values), "sim": spec.sim, "seed": spec.seed}
    for key in dict.fromkeys((*ROW_METRICS, metric)):
        row[key] = _scalar(m.get(key)) if key in m else None
    for key in OPTIONAL_ROW_METRICS:
        if key in m and key not in row:
            row[key] = _scalar(m[key])
    row["success"] = bool(m.get("success")) and outcome.error is None
    if isinstance(m.get("wbc_tick_us"), dict):
        row["wbc_tick_us_median"] = _scalar(m["wbc_tick_us"].get("median"))
    row["failure_reasons"] = list(m.get("failure_reasons") or ([] if outcome.error is None else ["error"]))
    row["error"] = outcome.error or m.get("error") or None
    return row


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    columns = list(dict.fromkeys(k for row in rows for k in row))
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for row in sorted(rows, key=lambda r: r["run"]):
            flat = dict(row)
            flat["failure_reasons"] = "; ".join(row.get("failure_reasons") or [])
            writer.writerow({k: "" if flat.get(k) is None else flat.get(k) for k in columns})


def summarize(rows: Sequence[dict[str, Any]], axes: Sequence[GridAxis], metric: str) -> list[dict[str, Any]]:
    """Per grid point: runs done, passed, the pass rate and the mean of ``metric`` (finite
    values of the runs that have it; None when none has)."""
    table = []
    for point in grid_points(axes):
        mine = [r for r in rows if all(r.get(k) == v for k, v in point.items())]
        values = [r.get(metric) for r in mine]
        finite = [float(v) for v in values if isinstance(v, (int, float)) and math.isfinite(v)]
        passed = sum(bool(r["success"]) for r in mine)
        table.append(
            {
                **point,
                "runs": len(mine),
                "passed": passed,
                "pass_rate": passed / len(mine) if mine else None,
                metric: sum(finite) / len(finite) if finite else None,
            }
        )
    return table


def format_summary(table: Sequence[dict[str, Any]], axes: Sequence[GridAxis], metric: str) -> str:
    heads = [a.key for a in axes] + ["passed", "pass rate", f"mean {metric}"]
    lines = []
    for entry in table:
        cells = [_fmt(entry[a.key]) for a in axes]
        cells.append(f"{entry['passed']}/{entry['runs']}")
        cells.append("-" if entry["pass_rate"] is None else f"{100 * entry['pass_rate']:.0f} %")
        cells.append("-" if entry[metric] is None else f"{entry[metric]:.4g}")
        lines.append(cells)
    widths = [max(len(h), *(len(c[i]) for c in lines)) if lines else len(h) for i, h in enumerate(heads)]
    out = ["  ".join(h.ljust(w) for h, w in zip(heads, widths, strict=True))]
    out += ["  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)) for cells in lines]
    return "\n".join(out)


def _fmt(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def plot_summary(
    out: Path, table: Sequence[dict[str, Any]], axes: Sequence[GridAxis], metric: str
) -> list[Path]:
    """``pass_rate.png`` and ``<metric>.png``: heat maps over the first two axes (averaged over
    any further axes), or bar plots for one axis; nothing without a grid."""
    if not axes:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    paths = []
    for name, label in (("pass_rate", "pass rate"), (metric, f"mean {metric}")):
        fig, ax = plt.subplots(figsize=(6, 4.5))
        if len(axes) == 1:
            a = axes[0]
            ys = [e[name] if e[name] is not None else math.nan for e in table]
            ax.bar([_fmt(v) for v in a.values], ys, color="tab:blue")
            ax.set_xlabel(a.key)
            ax.set_ylabel(label)
        else:
            a, b = axes[0], axes[1]
            grid = np.full((len(b.values), len(a.values)), math.nan)
            for i, va in enumerate(a.values):
                for j, vb in enumerate(b.values):
                    vals = [
                        e[name] for e in table if e[a.key] == va and e[b.key] == vb and e[name] is not None
                    ]
                    if vals:
                        grid[j, i] = sum(vals) / len(vals)
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
            for i in range(len(a.values)):
                for j in range(len(b.values)):
                    if math.isfinite(grid[j, i]):
                        ax.text(i, j, f"{grid[j, i]:.3g}", ha="center", va="center", color="w", fontsize=8)
            ax.set_xticks(range(len(a.values)), [_fmt(v) for v in a.values])
            ax.set_yticks(range(len(b.values)), [_fmt(v) for v in b.values])
            ax.set_xlabel(a.key)
            ax.set_ylabel(b.key)
            fig.colorbar(im, ax=ax, label=label)
        ax.set_title(label + (" (mean over the other axes)" if len(axes) > 2 else ""))
        fig.tight_layout()
        path = out / f"{name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


class Progress:
    """``rollwalk sweep: 3/8 runs (1 failed), 12 s elapsed, ETA 20 s`` on stderr."""

    def __init__(self, total: int, stream: Any = None) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.stream = stream if stream is not None else sys.stderr
        self.start = time.perf_counter()
        self.tty = getattr(self.stream, "isatty", lambda: False)()

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failed += not row["success"]
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        line = (
            f"rollwalk sweep: {self.done}/{self.total} runs ({self.failed} failed), "
            f"{elapsed:.0f} s elapsed, ETA {eta:.0f} s"
        )
        self.stream.write(("\r" + line) if self.tty else line + "\n")
        if self.tty and self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


def prepare_out(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        for name in ("results.jsonl", "results.csv", "pass_rate.png"):
            (out / name).unlink(missing_ok=True)
        probe = out / ".rollwalk-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"cannot write the sweep results to {out}: {exc.strerror or exc}") from None


def sweep(
    executor: Any, specs: Sequence[RunSpec], out: Path, metric: str, progress: Progress | None = None
) -> tuple[list[dict[str, Any]], bool]:
    """Run ``specs`` on ``executor``, appending each row to ``out/results.jsonl`` as it
    finishes; returns (the rows, whether a Ctrl-C stopped it)."""
    rows: list[dict[str, Any]] = []
    interrupted = False
    with open(out / "results.jsonl", "a") as f:
        try:
            for outcome in executor.run(specs):
                row = make_row(outcome, metric)
                rows.append(row)
                f.write(json.dumps(row) + "\n")
                f.flush()
                if progress is not None:
                    progress.update(row)
        except KeyboardInterrupt:
            interrupted = True
    return rows, interrupted
