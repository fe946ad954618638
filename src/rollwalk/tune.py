"""``rollwalk tune``: a random search over config keys, scored by closed-loop runs.

This is how the ``walking`` defaults were found (docs/architecture.md, "Walking on point
feet"): the gains and weights of a point-foot walker interact through the robot's dynamics,
and a few hundred short runs find a region that passes where hand tuning did not. Porting the
controller to another robot is the same job.

Each candidate is a set of values for the given keys (any ``--set`` key, dict entries
included, e.g. ``wbc.single_support_weights.com``). The first candidate is the scenario's
defaults (with the resolved config's values); after that, each key is perturbed by a Gaussian
of ``scale·0.15`` of its range (in log space for ``:log`` ranges) around the best candidate
so far (60 %) or the defaults (40 %), clipped to the range. A candidate runs on every
(simulator, seed) pair in order and stops at the first run that neither passed nor got
through half of its duration. Its score is the sum over its runs of
``10·passed + 10·(simulated time / requested duration)``. Every candidate is appended to a
JSON-lines file as it finishes, so an interrupted search keeps what it found.

With ``--workers N`` (or ``--backend ray``) the candidates are drawn ``N`` at a time around
the best of the batches before and run in parallel, one candidate a task of the executor
``rollwalk sweep`` uses (:mod:`rollwalk.runs`); with ``N = 1`` (the default) that is the search
above, run in this process. The search path depends on ``N``: a search is reproduced by its
``--search-seed`` and ``--workers``.
"""

from __future__ import annotations

import json
import math
import random
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rollwalk.config import get_value
from rollwalk.errors import ConfigError


@dataclass(frozen=True)
class ParameterRange:
    """One searched key: ``KEY=LO:HI`` or ``KEY=LO:HI:log`` (then ``0 < LO``)."""

    key: str
    low: float
    high: float
    log: bool = False

    @classmethod
    def parse(cls, text: str) -> ParameterRange:
        key, sep, spec = text.partition("=")
        parts = spec.split(":")
        if not sep or not key.strip() or len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "log"):
            raise ConfigError(f"--param {text!r}: expected KEY=LO:HI or KEY=LO:HI:log")
        try:
            low, high = float(parts[0]), float(parts[1])
        except ValueError:
            raise ConfigError(f"--param {text!r}: LO and HI must be numbers") from None
        log = len(parts) == 3
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise ConfigError(f"--param {text!r}: need finite LO < HI")
        if log and low <= 0.0:
            raise ConfigError(f"--param {text!r}: a log range needs LO > 0")
        return cls(key.strip(), low, high, log)

    def _to_unit(self, value: float) -> float:
        if self.log:
            return (math.log(value) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (value - self.low) / (self.high - self.low)

    def _from_unit(self, u: float) -> float:
        u = min(max(u, 0.0), 1.0)
        if self.log:
            value = math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        else:
            value = self.low + u * (self.high - self.low)
        return min(max(value, self.low), self.high)  # exp/log round-off stays inside too

    def perturb(self, center: float, rng: random.Random, scale: float) -> float:
        """A value near ``center`` (clipped into the range first), within the range."""
        center = min(max(center, self.low), self.high)
        return self._from_unit(self._to_unit(center) + rng.gauss(0.0, 0.15 * scale))


def current_value(config: Any, key: str) -> float:
    """The numeric value of ``key`` in ``config`` (a dotted path; dict entries allowed)."""
    try:
        value = get_value(config, key)
    except ConfigError:
        raise ConfigError(f"--param {key!r}: no such config key") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"--param {key!r}: not a number (it is {value!r})")
    return float(value)


def score(metrics: dict[str, Any]) -> float:
    """``10·passed + 10·(fraction of the requested duration that ran)``: the simulated time
    ``duration_s`` over ``requested_duration_s`` (``completed_duration`` is only whether the
    run went to the end, a bool)."""
    requested = metrics.get("requested_duration_s") or 0.0
    ran = float(metrics.get("duration_s") or 0.0)
    fraction = min(ran / requested, 1.0) if requested > 0 else 0.0
    return 10.0 * bool(metrics.get("success")) + 10.0 * fraction


RunFn = Callable[[dict[str, float], str, int], dict[str, Any]]
BatchFn = Callable[[list[dict[str, float]]], list[tuple[float, list[dict[str, Any]]]]]


def search(
    ranges: Sequence[ParameterRange],
    start: dict[str, float],
    run: RunFn | None,
    sims: Sequence[str],
    seeds: Sequence[int],
    budget: int,
    seed: int = 0,
    scale: float = 1.0,
    record: Callable[[dict[str, Any]], None] | None = None,
    batch: int = 1,
    evaluate_batch: BatchFn | None = None,
) -> tuple[float, dict[str, float]]:
    """Random search (module doc); ``run(values, sim, seed)`` returns a run's metrics.

    Candidates are drawn ``batch`` at a time around the best of the batches before (``batch=1``:
    around the best so far, the search of the module doc); ``evaluate_batch(candidates)``, when
    given, returns each candidate's :func:`evaluate_candidate` (e.g. on a process pool) instead of
    calling ``run`` here. Returns the best score and its values."""
    if budget < 1:
        raise ConfigError(f"--budget must be ≥ 1, got {budget}")
    if batch < 1:
        raise ConfigError(f"--workers must be ≥ 1, got {batch}")
    if evaluate_batch is None:
        if run is None:
            raise ValueError("search needs run or evaluate_batch")

        def evaluate_batch(candidates: list[dict[str, float]]) -> list[tuple[float, list[dict[str, Any]]]]:
            return [evaluate_candidate(run, values, sims, seeds) for values in candidates]

    rng = random.Random(seed)
    best_score, best = -math.inf, dict(start)
    for first in range(0, budget, batch):
        candidates = []
        for i in range(first, min(first + batch, budget)):
            if i == 0:
                candidates.append(dict(start))
            else:
                center = best if rng.random() < 0.6 else start
                candidates.append({r.key: r.perturb(center[r.key], rng, scale) for r in ranges})
        results = evaluate_batch(candidates)
        for i, (values, (total, runs)) in enumerate(zip(candidates, results, strict=True), first):
            entry = {"candidate": i, "score": total, "values": values, "runs": runs}
            if record is not None:
                record(entry)
            if total > best_score:
                best_score, best = total, values
    return best_score, best


def evaluate_candidate(
    run: RunFn, values: dict[str, float], sims: Sequence[str], seeds: Sequence[int]
) -> tuple[float, list[dict[str, Any]]]:
    """One candidate's score and its runs' summaries: ``run`` on every (simulator, seed) pair in
    order, stopping at the first run that neither passed nor got through half its duration."""
    total, runs = 0.0, []
    for sim in sims:
        for s in seeds:
            m = run(values, sim, s)
            total += score(m)
            runs.append({"sim": sim, "seed": s, **_summary(m)})
            if not m.get("success") and score(m) < 5.0:
                return total, runs
    return total, runs


def _summary(metrics: dict[str, Any]) -> dict[str, Any]:
    keys = ("success", "steps", "fall_reason", "qp_failures", "completed_duration", "failure_reasons")
    return {k: metrics.get(k) for k in keys}


def scenario_runner(base_config: Any, scenario: Any) -> RunFn:
    """``run(values, sim, seed)`` for :func:`search`: the base config with ``values`` applied,
    the simulator and the noise seed set, run in closed loop (no files written) — the run
    function ``rollwalk sweep`` uses too (:mod:`rollwalk.runs`, in this process)."""
    from rollwalk.runs import SerialExecutor

    return SerialExecutor(scenario, base_config).evaluate


def candidate_task(scenario: Any, base_config: Any, item: tuple[dict[str, float], list[str], list[int]]):
    """:func:`evaluate_candidate` of ``item = (values, sims, seeds)`` with the scenario's runs: the
    task an executor's ``map_unordered`` runs, one candidate in one worker."""
    values, sims, seeds = item
    return evaluate_candidate(scenario_runner(base_config, scenario), values, sims, seeds)


def executor_batches(executor: Any, sims: Sequence[str], seeds: Sequence[int]) -> BatchFn:
    """``evaluate_batch`` for :func:`search`: the candidates of a batch as tasks of ``executor``
    (:mod:`rollwalk.runs`), their results in the candidates' order; a candidate whose task
    raised raises here."""

    def evaluate_batch(candidates: list[dict[str, float]]) -> list[tuple[float, list[dict[str, Any]]]]:
        results: list[Any] = [None] * len(candidates)
        items = [(values, list(sims), list(seeds)) for values in candidates]
        for index, value, error in executor.map_unordered(candidate_task, items):
            if error is not None:
                raise error
            results[index] = value
        return results

    return evaluate_batch


def write_jsonl(path: Path) -> Callable[[dict[str, Any]], None]:
    def record(entry: dict[str, Any]) -> None:
        with open(path, "a") as f:
            f.write(json.dumps(entry) + "\n")

    return record


def set_lines(values: dict[str, float], keys: Iterable[str]) -> str:
    """The values as ``--set KEY=VALUE`` arguments (6 significant digits)."""
    return " ".join(f"--set {k}={values[k]:.6g}" for k in keys)
