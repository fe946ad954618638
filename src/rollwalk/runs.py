"""Run one configuration in closed loop and return its metrics; run many through an executor.

What ``rollwalk tune`` and ``rollwalk sweep`` share: :func:`configure` (the base config with a
set of key values, the simulator and the seed applied), :func:`run_config` (one closed-loop run,
no files written, the metrics dict back) and the executors that run a batch of
:class:`RunSpec` and yield each one's :class:`Outcome` as it finishes:

* :class:`SerialExecutor` — in this process, one after the other (``--workers 1``, and tune);
* :class:`ProcessExecutor` — a local ``ProcessPoolExecutor`` (spawned workers, each builds its
  own simulators; Ctrl-C in the parent stops the pool, the workers ignore SIGINT);
* :class:`RayExecutor` — Ray tasks (the optional extra ``rollwalk[ray]``).

A run that raises is an :class:`Outcome` with ``error`` set, never an exception out of the
batch (a Ctrl-C is the exception: it stops the batch).
"""

from __future__ import annotations

import copy
import os
import signal
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from rollwalk.config import set_value
from rollwalk.errors import DependencyError

Metrics = dict[str, Any]


@dataclass(frozen=True)
class RunSpec:
    """One run of a batch: key values applied on the base config, the simulator, the seed."""

    index: int
    values: Mapping[str, Any]
    sim: str
    seed: int


@dataclass
class Outcome:
    spec: RunSpec
    metrics: Metrics = field(default_factory=dict)
    error: str | None = None  # "Type: message" when the run raised


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def configure(base_config: Any, values: Mapping[str, Any], sim: str, seed: int) -> Any:
    """A copy of ``base_config`` with ``values`` set (by dotted key), then ``sim``, ``seed`` and
    ``noise.seed``."""
    config = copy.deepcopy(base_config)
    for key, value in values.items():
        set_value(config, key, value)
    set_value(config, "sim", sim)
    set_value(config, "seed", seed)
    set_value(config, "noise.seed", seed)
    return config


def run_config(scenario: Any, config: Any) -> Metrics:
    """One closed-loop run of ``config`` (no files written); its metrics
    (:func:`rollwalk.outputs.finalize_metrics`). A Ctrl-C during the run raises
    KeyboardInterrupt after the loop is closed."""
    from rollwalk.loop import ClosedLoop, finalize_metrics

    loop = ClosedLoop(config, scenario=scenario)
    try:
        log = loop.run()
        loop.derive_truth(log)
    finally:
        loop.close()
    if loop.interrupted:
        raise KeyboardInterrupt
    return finalize_metrics(scenario, loop.config, log, loop)


def run_spec(scenario: Any, base_config: Any, spec: RunSpec) -> Metrics:
    return run_config(scenario, configure(base_config, spec.values, spec.sim, spec.seed))


def attempt(scenario: Any, base_config: Any, spec: RunSpec) -> Outcome:
    """:func:`run_spec` with any exception (not a Ctrl-C) turned into a failed outcome."""
    try:
        return Outcome(spec, run_spec(scenario, base_config, spec))
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, never the end of the batch
        from rollwalk.interrupts import caused_by_interrupt

        if caused_by_interrupt(exc):
            raise KeyboardInterrupt from None
        return Outcome(spec, error=f"{type(exc).__name__}: {exc}")


class SerialExecutor:
    """In this process, in order."""

    workers = 1

    def __init__(self, scenario: Any, base_config: Any) -> None:
        self.scenario, self.base_config = scenario, base_config

    def evaluate(self, values: Mapping[str, Any], sim: str, seed: int) -> Metrics:
        """One run's metrics; an exception propagates (tune's candidates)."""
        return run_spec(self.scenario, self.base_config, RunSpec(0, dict(values), sim, seed))

    def run(self, specs: Sequence[RunSpec]) -> Iterator[Outcome]:
        for spec in specs:
            yield attempt(self.scenario, self.base_config, spec)

    def close(self) -> None:
        pass


# ---------------------------------------------------------------- local process pool
_WORKER: tuple[Any, Any] | None = None


def _init_worker(scenario: Any, base_config: Any) -> None:
    global _WORKER
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops the pool
    _WORKER = (scenario, base_config)


def _worker_attempt(spec: RunSpec) -> Outcome:
    assert _WORKER is not None
    return attempt(*_WORKER, spec)


class ProcessExecutor:
    """A local process pool of ``workers`` spawned processes (each imports rollwalk, loads the
    numba cache and builds its own simulators: a few seconds once per worker)."""

    def __init__(self, scenario: Any, base_config: Any, workers: int) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.workers = workers
        self._pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(scenario, base_config),
        )

    def run(self, specs: Sequence[RunSpec]) -> Iterator[Outcome]:
        from concurrent.futures import as_completed

        futures = {self._pool.submit(_worker_attempt, spec): spec for spec in specs}
        try:
            for future in as_completed(futures):
                try:
                    yield future.result()
                except Exception as exc:  # noqa: BLE001 - e.g. a worker killed (BrokenProcessPool)
                    yield Outcome(futures[future], error=f"{type(exc).__name__}: {exc}")
        except BaseException:  # Ctrl-C (or the consumer stopped): no new runs, stop the running ones
            self.close(kill=True)
            raise

    def close(self, kill: bool = False) -> None:
        if kill:
            processes = list(getattr(self._pool, "_processes", {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for p in processes:
                if p.is_alive():
                    p.terminate()
            for p in processes:
                p.join(timeout=5)
        else:
            self._pool.shutdown(wait=True)


# ---------------------------------------------------------------- Ray
RAY_HINT = 'the ray backend needs Ray: pip install "rollwalk[ray]"'


def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise DependencyError(RAY_HINT) from None
    return ray


class RayExecutor:
    """Ray tasks (one CPU each) on a local Ray (``address`` None) or a cluster."""

    def __init__(self, scenario: Any, base_config: Any, workers: int, address: str | None = None) -> None:
        ray = import_ray()
        self._ray = ray
        self.workers = workers
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"address": address} if address else {"num_cpus": workers}
            ray.init(include_dashboard=False, logging_level="ERROR", log_to_driver=False, **kwargs)
        self._context = ray.put((scenario, base_config))
        self._task = ray.remote(num_cpus=1)(_ray_attempt)

    def run(self, specs: Sequence[RunSpec]) -> Iterator[Outcome]:
        ray = self._ray
        pending = {self._task.remote(self._context, spec): spec for spec in specs}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    spec = pending.pop(ref)
                    try:
                        yield ray.get(ref)
                    except Exception as exc:  # noqa: BLE001 - a task that died is a failed row
                        yield Outcome(spec, error=f"{type(exc).__name__}: {exc}")
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise

    def close(self) -> None:
        self._ray.shutdown()


def _ray_attempt(context: tuple[Any, Any], spec: RunSpec) -> Outcome:
    return attempt(context[0], context[1], spec)


def make_executor(
    scenario: Any, base_config: Any, workers: int, backend: str = "local", address: str | None = None
) -> SerialExecutor | ProcessExecutor | RayExecutor:
    if backend == "ray":
        return RayExecutor(scenario, base_config, workers, address)
    if workers <= 1:
        return SerialExecutor(scenario, base_config)
    return ProcessExecutor(scenario, base_config, workers)
