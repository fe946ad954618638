"""Fixtures shared by the whole suite."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import pytest

from rollwalk.constants import default_to_single_threaded_math  # imports no NumPy

# The closed-loop tests take the FP path of the CLI and the sweeps' workers (one BLAS/OpenMP
# thread, set before NumPy loads): a multi-threaded BLAS sums in another order, and a marginal
# run amplifies the last bits (the barrier, PyBullet, seed 0: a capture step after the shift on
# the multi-threaded path, none as a CLI run).
default_to_single_threaded_math()


@dataclass
class CliResult:
    returncode: int
    stdout: str
    stderr: str
    warnings: list[str]


@pytest.fixture
def cli_in_process(capfd):
    """``cli_in_process(*args)``: ``rollwalk.cli.main(args)`` in the test process, its exit
    code, stdout and stderr (captured at the file-descriptor level, C libraries' writes included)
    and the Python warnings raised on the way. A process per call (``python -m rollwalk.cli``)
    costs ~2.5 s of imports; the tests that need the real process keep a few of those."""
    from rollwalk.cli import main

    def call(*args: str) -> CliResult:
        capfd.readouterr()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                code = main(list(args))
            except SystemExit as exc:  # argparse's errors
                code = exc.code
        out = capfd.readouterr()
        return CliResult(code, out.out, out.err, [str(w.message) for w in caught])

    return call
