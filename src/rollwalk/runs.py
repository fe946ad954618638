"""Run one configuration in closed loop and return its metrics; run many through an executor.

What ``rollwalk tune`` and ``rollwalk sweep`` share: :func:`configure` (the base config with a
set of key values, the simulator and the seed applied), :func:`run_config` (one closed-loop run,
no files written, the metrics dict back) and the executors that run a batch of
:class:`RunSpec` and yield each one's :class:`Outcome` as it finishes:

* :class:`SerialExecutor` — in this process, one after the other (``--workers 1``, and tune);
* :class:`ProcessExecutor` — a local ``ProcessPoolExecutor`` (spawned workers, each builds its
  own simulators; Ctrl-C in the parent stops the pool, the workers ignore SIGINT);
* :class:`RayExecutor` — Ray tasks (the optional extra ``rollwalk[ray]``).

Each also maps any module-level ``fn(scenario, base_config, item)`` over items
(``map_unordered``): ``rollwalk tune`` runs its candidates that way, one candidate a task.

A run that raises is an :class:`Outcome` with ``error`` set, never an exception out of the
batch (a Ctrl-C is the exception: it stops the batch).
"""

from __future__ import annotations

import copy
import os
import signal
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from rollwalk.config import set_value
from rollwalk.constants import SINGLE_THREAD_VARIABLES
from rollwalk.errors import DependencyError

Metrics = dict[str, Any]
TaskFn = Callable[[Any, Any, Any], Any]  # fn(scenario, base_config, item): a module-level function
Mapped = tuple[int, Any, "BaseException | None"]  # (item index, fn's value, the exception it raised)

# numerical libraries' thread pools, one thread each in a worker: a worker is one of N processes
# on N cores, and a second thread per worker (OpenBLAS starts one per core) can only compete;
# the CLI's own process has the same (rollwalk.constants), so a run's figures do not depend on
# whether it ran alone or in a sweep
WORKER_THREAD_VARIABLES = SINGLE_THREAD_VARIABLES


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

    def map_unordered(self, fn: TaskFn, items: Sequence[Any]) -> Iterator[Mapped]:
        """``(index, fn(scenario, base_config, item), None)`` for each item, in order here; an
        exception raised by ``fn`` propagates."""
        for index, item in enumerate(items):
            yield index, fn(self.scenario, self.base_config, item), None

    def close(self) -> None:
        pass


# ---------------------------------------------------------------- local process pool
_WORKER: tuple[Any, Any] | None = None


def _init_worker(scenario: Any, base_config: Any) -> None:
    global _WORKER
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops the pool
    _WORKER = (scenario, base_config)


def _worker_call(fn: TaskFn, item: Any) -> Any:
    assert _WORKER is not None
    return fn(*_WORKER, item)


def _attempt_task(scenario: Any, base_config: Any, spec: RunSpec) -> Outcome:
    return attempt(scenario, base_config, spec)


def _single_threaded_environment() -> dict[str, str]:
    """The variables of :data:`WORKER_THREAD_VARIABLES` a worker inherits (those set already are
    kept): the environment is read when a worker starts, before it imports NumPy."""
    return {name: os.environ.get(name, "1") for name in WORKER_THREAD_VARIABLES}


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
        self._environment = _single_threaded_environment()

    def map_unordered(self, fn: TaskFn, items: Sequence[Any]) -> Iterator[Mapped]:
        """``(index, fn(scenario, base_config, item), error)`` for each item as it finishes in a
        worker; ``error`` is the exception ``fn`` raised (or the pool's, e.g. a worker killed),
        then the value is None."""
        from concurrent.futures import as_completed

        saved = {name: os.environ.get(name) for name in self._environment}
        os.environ.update(self._environment)  # the workers start at the first submissions
        try:
            futures = {self._pool.submit(_worker_call, fn, item): i for i, item in enumerate(items)}
        finally:
            for name, value in saved.items():
                if value is None:
                    os.environ.pop(name, None)
                else:
                    os.environ[name] = value
        try:
            for future in as_completed(futures):
                try:
                    value, error = future.result(), None
                except Exception as exc:  # noqa: BLE001 - the caller decides (a row, or raise)
                    value, error = None, exc
                yield futures[future], value, error
        except BaseException:  # Ctrl-C (or the consumer stopped): no new runs, stop the running ones
            self.close(kill=True)
            raise

    def run(self, specs: Sequence[RunSpec]) -> Iterator[Outcome]:
        for index, outcome, error in self.map_unordered(_attempt_task, specs):
            if error is not None:  # e.g. a worker killed (BrokenProcessPool)
                outcome = Outcome(specs[index], error=f"{type(error).__name__}: {error}")
            yield outcome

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
        self._task = ray.remote(num_cpus=1)(_ray_call)

    def map_unordered(self, fn: TaskFn, items: Sequence[Any]) -> Iterator[Mapped]:
        """As :meth:`ProcessExecutor.map_unordered`, each item a Ray task."""
        ray = self._ray
        pending = {self._task.remote(self._context, fn, item): i for i, item in enumerate(items)}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    index = pending.pop(ref)
                    try:
                        value, error = ray.get(ref), None
                    except Exception as exc:  # noqa: BLE001 - a task that died
                        value, error = None, exc
                    yield index, value, error
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise

    def run(self, specs: Sequence[RunSpec]) -> Iterator[Outcome]:
        for index, outcome, error in self.map_unordered(_attempt_task, specs):
            if error is not None:  # a task that died is a failed row
                outcome = Outcome(specs[index], error=f"{type(error).__name__}: {error}")
            yield outcome

    def close(self) -> None:
        self._ray.shutdown()


def _ray_call(context: tuple[Any, Any], fn: TaskFn, item: Any) -> Any:
    return fn(context[0], context[1], item)


def make_executor(
    scenario: Any, base_config: Any, workers: int, backend: str = "local", address: str | None = None
) -> SerialExecutor | ProcessExecutor | RayExecutor:
    if backend == "ray":
        return RayExecutor(scenario, base_config, workers, address)
    if workers <= 1:
        return SerialExecutor(scenario, base_config)
    return ProcessExecutor(scenario, base_config, workers)
