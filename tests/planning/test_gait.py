"""Gait state machine: scripted event sequences, hybrid-window timing."""

import math

import pytest

from rollwalk.errors import InfeasibleProblemError
from rollwalk.planning import (
    ContactPhase,
    GaitEvent,
    GaitStateMachine,
    LocomotionMode,
    Side,
    plan_hybrid_window,
)

DS, LS, RS = ContactPhase.DS, ContactPhase.LS, ContactPhase.RS
ROLL, WALK, HYBRID = LocomotionMode.ROLL, LocomotionMode.WALK, LocomotionMode.HYBRID


def run(machine, times):
    return [(round(t, 3), (s := machine.update(t)).mode, s.phase) for t in times]


def test_roll_hybrid_roll_sequence_and_timing():
    g = GaitStateMachine(step_duration=0.3, weight_shift_duration=0.2)
    assert g.update(1.0).phase is DS and g.update(1.0).time_left_s == math.inf
    s = g.process_event(GaitEvent.HYBRID, 1.0)
    assert s.mode is HYBRID and s.phase is DS and s.current.weight_shift
    # weight shift 1.0-1.2, half step LS 1.2-1.35, then RS 1.35-1.65, LS 1.65-1.95, ...
    assert s.next.phase is LS and s.next.duration_s == pytest.approx(0.15)
    assert s.time_left_s == pytest.approx(0.2)
    seq = run(g, [1.1, 1.2, 1.34, 1.35, 1.6])
    assert [p for *_, p in seq] == [DS, LS, LS, RS, RS]
    s = g.update(1.6)
    assert s.support_side == -1 and s.swing_side is Side.LEFT and s.time_left_s == pytest.approx(0.05)
    assert g.update(1.65).phase is LS
    # rolling request mid-step: the wheel lands first
    g.process_event(GaitEvent.ROLL, 1.7)
    assert g.update(1.9).phase is LS
    s = g.update(1.95)
    assert (s.mode, s.phase) == (ROLL, DS) and s.current.start_s == pytest.approx(1.95)
    assert s.step_index == 3
    phases = [(p.mode, p.phase) for p in g.history]
    assert phases == [(ROLL, DS), (HYBRID, DS), (HYBRID, LS), (HYBRID, RS), (HYBRID, LS)]
    durations = [p.duration_s for p in g.history[1:]]
    assert durations == pytest.approx([0.2, 0.15, 0.3, 0.3])


def test_walk_then_hybrid_switch_at_step_boundary():
    g = GaitStateMachine(0.4, 0.4, first_stance=RS, first_step_fraction=1.0)
    g.process_event(GaitEvent.WALK, 0.0)
    assert g.update(0.5).phase is RS and g.update(0.5).mode is WALK
    g.process_event(GaitEvent.HYBRID, 0.6)
    assert g.update(0.7).mode is WALK  # the current step keeps its mode
    s = g.update(0.85)
    assert (s.mode, s.phase) == (HYBRID, LS)


def test_from_config():
    from rollwalk.planning import PlannerConfig

    g = GaitStateMachine.from_config(PlannerConfig(step_duration=0.4, first_step_fraction=0.25))
    g.process_event(GaitEvent.WALK, 0.0)
    assert g.status().next.duration_s == pytest.approx(0.1)


def test_roll_request_during_weight_shift_returns_at_once():
    g = GaitStateMachine()
    g.process_event(GaitEvent.HYBRID, 0.0)
    s = g.process_event(GaitEvent.ROLL, 0.1)
    assert (s.mode, s.phase) == (ROLL, DS)
    assert g.update(5.0).phase is DS


def test_time_must_not_go_backwards():
    g = GaitStateMachine()
    g.update(1.0)
    with pytest.raises(ValueError):
        g.update(0.5)


def test_hybrid_window_at_paper_speed():
    v, Ts, margin = 4.5, 0.35, 0.3
    w = plan_hybrid_window(0.0, v, 5.0, 5.5, Side.LEFT, Ts, margin, t_now=0.0, weight_shift_duration=0.3)
    a, b = 5.0 - margin, 5.5 + margin
    # the left wheel is in the air from before it reaches a until after it passes b
    assert w.swing_start_s <= a / v and w.swing_end_s >= b / v
    assert w.swing_end_s - w.swing_start_s == pytest.approx(Ts)
    # weight shift, then at once the left-wheel swing (a full step): the right wheel never lifts
    assert [(p.phase, p.weight_shift) for p in w.phases] == [(DS, True), (RS, False)]
    assert w.switch_time_s == pytest.approx(w.swing_start_s - 0.3)
    assert w.phases[-1].duration_s == pytest.approx(Ts)
    # with a lead step, that step is the half step after the shift
    w1 = plan_hybrid_window(0.0, v, 5.0, 5.5, Side.LEFT, Ts, margin, weight_shift_duration=0.3, lead_steps=1)
    assert [(p.phase, p.weight_shift) for p in w1.phases] == [(DS, True), (LS, False), (RS, False)]
    assert w1.switch_time_s == pytest.approx(w.swing_start_s - 0.3 - Ts / 2)
    g = GaitStateMachine(Ts, 0.3)
    g.schedule(w, 0.0)
    assert g.update(w.switch_time_s - 0.01).mode is ROLL
    assert g.update(w.switch_time_s + 0.01).current.weight_shift
    mid = 0.5 * (w.swing_start_s + w.swing_end_s)
    s = g.update(mid)
    assert s.phase is RS and s.swing_side is Side.LEFT
    assert g.update(w.end_s + 0.01).mode is ROLL


def test_hybrid_window_lead_steps_keep_the_swing_side():
    for lead in (1, 2, 3):
        w = plan_hybrid_window(0.0, 2.0, 8.0, 8.3, Side.RIGHT, 0.3, 0.1, lead_steps=lead, trail_steps=1)
        swing = [p for p in w.phases if p.start_s == pytest.approx(w.swing_start_s)]
        assert swing and swing[0].phase is LS  # right wheel in the air
        assert len(w.phases) == 1 + lead + 1 + 1
        assert w.phases[1].duration_s == pytest.approx(0.15) and w.phases[-1].duration_s == pytest.approx(0.3)


def test_hybrid_window_infeasible_cases():
    with pytest.raises(InfeasibleProblemError):  # 0.5 m + margins at 1 m/s needs > Ts
        plan_hybrid_window(0.0, 1.0, 5.0, 5.5, Side.LEFT, 0.35, 0.1)
    with pytest.raises(InfeasibleProblemError):  # too close: should have started already
        plan_hybrid_window(0.0, 4.5, 0.6, 1.1, Side.LEFT, 0.35, 0.2, weight_shift_duration=0.3)
    with pytest.raises(ValueError):
        plan_hybrid_window(0.0, 0.0, 5.0, 5.5, Side.LEFT, 0.35, 0.1)
    with pytest.raises(ValueError):
        plan_hybrid_window(float("nan"), 1.0, 5.0, 5.5, Side.LEFT, 0.35, 0.1)
