"""WBC fuzzing, the CI sample (issue 14, item 5): ``rollwalk fuzz --n 100000`` is the big run."""

from __future__ import annotations

import numpy as np
import pytest

from rollwalk.references import ContactPhase, LocomotionMode, TaskReferences
from rollwalk.robot import RobotModel
from rollwalk.robot.state import state_from_qv
from rollwalk.wbc import WholeBodyController
from rollwalk.wbc.fuzz import InputGenerator, check_torques, fuzz


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.default()


def test_300_random_inputs_give_finite_torques_within_the_limits(robot: RobotModel) -> None:
    report = fuzz(300, seed=7, robot=robot)
    assert report.inputs == 300
    assert report.failure_count == 0, report.failures
    assert report.kinds.get("plausible", 0) > 50 and report.kinds.get("state.q", 0) > 10


def test_with_the_external_wrench_observer_on_too(robot: RobotModel) -> None:
    """The observer keeps its state across inputs (rollwalk.wbc.momentum_observer): a corrupted
    or absurd state must not poison the following ones."""
    from rollwalk.wbc import WBCConfig

    report = fuzz(300, seed=8, robot=robot, config=WBCConfig(external_wrench_observer="on"))
    assert report.inputs == 300
    assert report.failure_count == 0, report.failures


def test_the_generator_makes_non_finite_and_extreme_inputs(robot: RobotModel) -> None:
    gen = InputGenerator(robot, seed=1, corrupt_probability=1.0)
    samples = [gen.sample() for _ in range(200)]
    non_finite = sum(not np.all(np.isfinite(s.q)) or not np.all(np.isfinite(s.v)) for s, _, _ in samples)
    assert non_finite > 20
    assert {r.phase for _, r, _ in samples} == set(ContactPhase)


def test_check_torques_catches_what_it_should() -> None:
    limit = np.full(12, 10.0)
    assert check_torques(np.zeros(12), limit) == ""
    assert "non-finite" in check_torques(np.full(12, np.nan), limit)
    assert "beyond" in check_torques(np.full(12, 11.0), limit)
    assert "array" in check_torques([0.0] * 12, limit)


def test_a_nan_state_when_walking_begins_does_not_latch_the_wheel_locks(robot: RobotModel) -> None:
    """Found while reading what a non-finite state does (the fuzzer's property does not catch
    it: the torques stay finite): the wheel locks latch the wheel angles on the tick walking
    begins; a NaN state on that tick latched NaN angles and every later walking tick fell back.
    A non-finite state now goes to the fallback before anything reads it."""
    wbc = WholeBodyController(robot)
    q = robot.nominal_configuration()
    state = state_from_qv(robot, 0.0, q, np.zeros(robot.nv))
    refs = TaskReferences(
        mode=LocomotionMode.WALK,
        com_position_world=state.com_position_world.copy(),
        wheel_centre_position_world=state.wheel_centre_position_world.copy(),
        wheels_locked=True,
    )
    bad = state_from_qv(robot, 0.0, q, np.zeros(robot.nv))
    bad.q = bad.q.copy()
    bad.q[robot.nq - 1] = np.nan  # a wheel angle's sin
    tau = wbc.compute(bad, refs)
    assert wbc.last_solution.fallback and np.all(np.isfinite(tau))
    for _ in range(3):
        wbc.compute(state, refs)
        assert not wbc.last_solution.fallback, wbc.last_solution.message
