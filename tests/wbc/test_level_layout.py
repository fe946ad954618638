"""The assembler's preallocated layout (``build_levels``) against its per-task assembly
(``build_levels_reference``, each task's Python ``rows`` in arrays of its own), and the compiled
accelerator against the Python rows it replaces: the same stacked, weighted rows, bitwise, in
the same order, for every contact pattern (double/left/right support, rolling or walking)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.spatial.transform
from wbc_helpers import BaseHeightTask

from rollwalk.benchmarks.wbc import default_states
from rollwalk.references import ContactPhase
from rollwalk.robot import RobotModel
from rollwalk.wbc import WBCConfig, WholeBodyController, register_task
from rollwalk.wbc.assembly import HARD_KERNEL_CLASSES, KERNEL_KINDS, Layout
from rollwalk.wbc.hqp import stack_level
from rollwalk.wbc.registry import unregister_task
from rollwalk.wbc.stack import num_variables

ROBOT = RobotModel.default()
SETTINGS = [
    {},
    {"camber_stance_wheels": True},
    {"nonholonomic_form": "paper", "rolling_velocity_gain": 5.0, "acceleration_damping": 2.0},
    {"stance_wheel_axes": 1, "weights": {"com": 1.0}},
    {"single_support_levels": {"com": 1, "base_yaw": 1, "base_orientation": 2, "posture": 2}},
]


def _assert_levels_equal(fast, reference, n):
    assert len(fast) == len(reference)
    for level, (a, b) in enumerate(zip(fast, reference, strict=True)):
        (ea, ia), (eb, ib) = stack_level(a, n, hard=level == 0), stack_level(b, n, hard=level == 0)
        np.testing.assert_array_equal(ea.A, eb.A)
        np.testing.assert_array_equal(ea.b, eb.b)
        np.testing.assert_array_equal(ia.C, ib.C)
        np.testing.assert_array_equal(ia.upper, ib.upper)
        np.testing.assert_array_equal(ia.lower, ib.lower)


def _cases(steer: bool):
    """(state, refs) over the six contact patterns; ``steer``: non-zero heading and base
    orientation references (the kernel's other branch)."""
    phases = [ContactPhase.DS, ContactPhase.LS, ContactPhase.RS]
    rng = np.random.default_rng(11)
    for k, (state, refs) in enumerate(default_states(ROBOT, 24, seed=7)):
        refs = dataclasses.replace(refs, phase=phases[k % 3], wheels_locked=bool((k // 3) % 2))
        if steer:
            rotation = scipy.spatial.transform.Rotation.from_rotvec(rng.uniform(-0.3, 0.3, 3))
            refs = dataclasses.replace(
                refs,
                wheel_heading_world=rng.uniform(-0.5, 0.5, 2),
                wheel_heading_rate_world=rng.uniform(-1.0, 1.0, 2) * (k % 2),  # turning, or not
                base_rotation_world=rotation.as_matrix(),
            )
        yield state, refs


@pytest.mark.parametrize("settings", SETTINGS)
def test_preallocated_levels_equal_the_per_task_assembly(settings):
    wbc = WholeBodyController(ROBOT, WBCConfig(**settings))
    for state, refs in _cases(steer=False):
        wbc.configuration.update(state.q, state.v)
        n = wbc.num_variables(refs)  # the moment block exists only in line-contact patterns
        assert n == num_variables(ROBOT.nv, ROBOT.num_wheels, moments=refs.wheels_locked)
        reference = wbc.build_levels_reference(refs)
        T_ref, t0_ref = (np.array(a) for a in wbc.torque_limits.torque_map)
        rolling_ref = [np.array(r.A) for r in wbc._rolling_rows]
        fast = wbc.build_levels(refs)
        _assert_levels_equal(fast, reference, n)
        T, t0 = wbc.torque_limits.torque_map
        np.testing.assert_array_equal(T, T_ref)
        np.testing.assert_array_equal(t0, t0_ref)
        assert len(wbc._rolling_rows) == len(rolling_ref)
        for rows, A in zip(wbc._rolling_rows, rolling_ref, strict=True):
            np.testing.assert_array_equal(rows.A, A)


# the single-support levels with the base's roll, pitch and yaw rows as tasks of their own
AXES = {
    "single_support_levels": {
        **WBCConfig().single_support_levels,
        "base_roll": 2,
        "base_pitch": 2,
        "base_yaw": 1,
    }
}


@pytest.mark.parametrize("steer", [False, True])
@pytest.mark.parametrize("settings", [SETTINGS[0], SETTINGS[1], AXES])
def test_the_kernel_writes_the_rows_of_the_python_implementation(settings, steer):
    """Every task class with a compiled accelerator (soft tasks and level-0 constraints)
    against its Python rows: the same layout
    filled with and without the kernel, bitwise; also with heading and base-orientation
    references (ψ* ≠ 0, R* ≠ I: the heading's other branch)."""
    wbc = WholeBodyController(ROBOT, WBCConfig(**settings))
    assembler, config = wbc.assembler, wbc.configuration
    covered = set()
    rng = np.random.default_rng(4)
    for state, refs in _cases(steer):
        # the layouts are built at another state: what fill refreshes must then be rewritten
        config.update(state.q, state.v + rng.normal(scale=0.3, size=state.v.size))
        pattern = assembler.pattern(refs)
        n = assembler.num_variables(pattern)
        entries = assembler.entries(pattern)
        covered |= {type(e.task) for e in entries if type(e.task) in KERNEL_KINDS and e.level > 0}
        covered |= {type(e.task) for e in entries if type(e.task) in HARD_KERNEL_CLASSES and e.level == 0}
        python_layout = Layout(entries, config, refs, n, accelerate=False)
        kernel_layout = Layout(entries, config, refs, n)
        config.update(state.q, state.v)
        python, kernel = python_layout.fill(config, refs), kernel_layout.fill(config, refs)
        reference = assembler.reference(config, refs)[0]
        _assert_levels_equal(python, reference, n)
        _assert_levels_equal(kernel, reference, n)
    base_axes = {k for k, kind in KERNEL_KINDS.items() if kind == "BASE_AXIS"}
    expected = set(KERNEL_KINDS) | set(HARD_KERNEL_CLASSES)  # every accelerated class compared
    assert covered == (expected if settings is AXES else expected - base_axes)


def test_a_registered_task_without_a_kernel_runs_through_the_python_rows():
    register_task(BaseHeightTask)
    try:
        levels = {**WBCConfig().levels, "base_height": 1}
        config = WBCConfig(levels=levels, weights={**WBCConfig().weights, "base_height": 3.0})
        wbc = WholeBodyController(ROBOT, config)
        task = wbc.task("base_height")
        state, refs = next(_cases(steer=False))
        wbc.compute(state, refs)
        assert wbc.last_solution.success
        reference = wbc.build_levels_reference(refs)
        rows = next(t for t in reference[1].tasks if t.name == "base_height")
        assert rows.weight == 3.0
        c = wbc.configuration
        np.testing.assert_array_equal(rows.rows.A[0, : ROBOT.nv], task.jacobian(c)[0])
        assert rows.rows.b[0] == (task.desired_acceleration(c, refs) - task.drift(c))[0]
        _assert_levels_equal(wbc.build_levels(refs), reference, wbc.num_variables(refs))
        # in single support it is left out: the single-support map does not name it
        single = dataclasses.replace(refs, phase=ContactPhase.LS)
        assert all(t.name != "base_height" for lv in wbc.build_levels_reference(single) for t in lv.tasks)
    finally:
        unregister_task(BaseHeightTask.name)
    with pytest.raises(ValueError, match="unknown WBC tasks"):
        WBCConfig(levels={"base_height": 1})


def test_torque_outputs_kernel_matches_python():
    """The compiled post-solve checks (configuration_kernels.torque_outputs) against
    controller.torque_outputs_python on every contact pattern's layout: the same clip and ratio
    bitwise, the rolling residual to round-off (NumPy's BLAS sums in another order), the same
    refusal of non-finite torques."""
    from rollwalk.wbc.configuration_kernels import torque_outputs
    from rollwalk.wbc.controller import torque_outputs_python

    wbc = WholeBodyController(ROBOT)
    rng = np.random.default_rng(5)
    limit = wbc.effort_limit
    patterns = 0
    for state, refs in _cases(steer=False):
        wbc.compute(state, refs)
        layout = wbc._layout
        A0, b0 = layout.hard_equalities
        assert layout.rolling_index.size == 3 * sum(refs.wheel_contact)
        for rows, start in zip(layout.rolling_rows, layout.rolling_index[::3], strict=True):
            np.testing.assert_array_equal(rows.A, A0[start : start + 3])
        patterns += bool(layout.rolling_index.size)
        x = rng.normal(size=layout.n)
        tau = rng.normal(size=limit.size) * limit * 1.5  # some beyond the limits
        tau_k, tau_p = tau.copy(), tau.copy()
        ok_k, ratio_k, res_k = torque_outputs(tau_k, limit, x, A0, b0, layout.rolling_index)
        ok_p, ratio_p, res_p = torque_outputs_python(tau_p, limit, x, layout.rolling_rows)
        assert ok_k and ok_p and ratio_k == ratio_p > 1.0
        np.testing.assert_array_equal(tau_k, tau_p)
        assert np.all(np.abs(tau_k) <= limit)
        assert res_k == pytest.approx(res_p, rel=1e-12, abs=1e-12) and res_p > 0
        tau[3] = np.nan
        bad = tau.copy()
        assert torque_outputs(bad, limit, x, A0, b0, layout.rolling_index)[0] is False
        assert torque_outputs_python(tau, limit, x, layout.rolling_rows)[0] is False
        np.testing.assert_array_equal(bad, tau)  # untouched
    assert patterns > 0
