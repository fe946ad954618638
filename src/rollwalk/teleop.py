"""``rollwalk teleop``: drive a :class:`rollwalk.Session` from the keyboard in MuJoCo's viewer.

:class:`TeleopKeys` is the pure part (a key code in, a command change or an event queued; no
window), tested through a Session without a display; :func:`run_teleop` is the real-time loop
around ``mujoco.viewer.launch_passive``. Every key the viewer does not bind itself is used:
the letters and 0–5 toggle the viewer's own rendering flags, so the keys are these (GLFW codes):

=================  ===============================================================
↑ / ↓              forward speed v_x* ± 0.1 m/s
PageUp / PageDown  lateral speed v_y* ± 0.05 m/s (left / right)
← / →              yaw rate ± 0.2 rad/s
7 / 9              one hybrid step of the left / right wheel (hybrid-* scenarios)
8                  push the base forward (80 N for 0.1 s)
6                  zero the command
Space              pause / resume
Enter              reset the robot
=================  ===============================================================
"""

from __future__ import annotations

import math
import threading
import time
import warnings
from collections import deque
from dataclasses import dataclass, replace

from rollwalk.errors import DependencyError
from rollwalk.rotations import to_yaw_frame
from rollwalk.scenarios.scenario import ScenarioConfig
from rollwalk.session import MAX_YAW_RATE, Command, Session

# GLFW key codes (what mujoco.viewer's key_callback receives)
KEY_SPACE, KEY_ENTER = 32, 257
KEY_RIGHT, KEY_LEFT, KEY_DOWN, KEY_UP = 262, 263, 264, 265
KEY_PAGE_UP, KEY_PAGE_DOWN = 266, 267
KEY_6, KEY_7, KEY_8, KEY_9 = 54, 55, 56, 57

FORWARD_STEP = 0.1  # [m/s] per key press
LATERAL_STEP = 0.05  # [m/s]
YAW_RATE_STEP = 0.2  # [rad/s]
MAX_FORWARD = 2.0  # [m/s] the teleop's own bound on |v_x*|
MAX_LATERAL = 0.3  # [m/s]
PUSH_FORCE_WORLD = (80.0, 0.0, 0.0)  # [N]
PUSH_DURATION_S = 0.1  # [s]
REAL_TIME_SLICE_S = 1.0 / 60.0  # [s] shortest wall time between two viewer syncs
MAX_TICKS_PER_SYNC = 100  # control ticks at most between two syncs (the window stays responsive)


def _clip(value: float, bound: float) -> float:
    return round(max(-bound, min(bound, value)), 6)  # no 0.30000000000000004 on the screen


@dataclass
class TeleopKeys:
    """The keyboard's state: the command it sets and the events waiting for the loop.

    :meth:`press` may be called from the viewer's thread; :meth:`apply` runs the queued events
    on a session in the loop's thread and returns their names."""

    command: Command = Command()
    paused: bool = False
    stepping: bool = False  # hybrid steps allowed (the scenario is set up for single support)

    def __post_init__(self) -> None:
        self._events: deque[str] = deque()
        self._lock = threading.Lock()

    def press(self, key: int) -> None:
        """Apply one key press (module docstring); unknown keys are ignored."""
        with self._lock:
            c = self.command
            if key == KEY_UP:
                self.command = replace(c, vx=_clip(c.vx + FORWARD_STEP, MAX_FORWARD))
            elif key == KEY_DOWN:
                self.command = replace(c, vx=_clip(c.vx - FORWARD_STEP, MAX_FORWARD))
            elif key == KEY_PAGE_UP:
                self.command = replace(c, vy=_clip(c.vy + LATERAL_STEP, MAX_LATERAL))
            elif key == KEY_PAGE_DOWN:
                self.command = replace(c, vy=_clip(c.vy - LATERAL_STEP, MAX_LATERAL))
            elif key == KEY_LEFT:
                self.command = replace(c, yaw_rate=_clip(c.yaw_rate + YAW_RATE_STEP, MAX_YAW_RATE))
            elif key == KEY_RIGHT:
                self.command = replace(c, yaw_rate=_clip(c.yaw_rate - YAW_RATE_STEP, MAX_YAW_RATE))
            elif key == KEY_6:
                self.command = Command()
            elif key == KEY_SPACE:
                self.paused = not self.paused
            elif key == KEY_7 and self.stepping:
                self._events.append("step_left")
            elif key == KEY_9 and self.stepping:
                self._events.append("step_right")
            elif key == KEY_8:
                self._events.append("push")
            elif key == KEY_ENTER:
                self._events.append("reset")

    def apply(self, session: Session) -> list[str]:
        """Run the queued events on ``session``; the names of those that took effect (a hybrid
        step is refused unless the gait is rolling in double support)."""
        with self._lock:
            events, self._events = list(self._events), deque()
        done = []
        for event in events:
            if event == "reset":
                session.reset(rebuild=False)
                self.command = Command()
                done.append(event)
            elif event == "push":
                session.push(PUSH_FORCE_WORLD, PUSH_DURATION_S)
                done.append(event)
            elif session.hybrid_step("left" if event == "step_left" else "right"):
                done.append(event)
        return done


def overlay(
    keys: TeleopKeys,
    speed_world: tuple[float, float],
    mode: str,
    phase: str,
    note: str,
    time_s: float = 0.0,
    real_time_factor: float = math.nan,
) -> tuple[str, str]:
    """The two text columns shown in the viewer: labels, values (``speed_world``: the estimated
    CoM velocity [m/s], forward and lateral in the heading frame; ``real_time_factor``:
    simulated over wall time since the last reset)."""
    c = keys.command
    labels = "command v_x, v_y [m/s]\nyaw rate [rad/s]\nestimated v_x, v_y [m/s]\ngait\ntime [s]\n"
    values = (
        f"{c.vx:+.2f}, {c.vy:+.2f}\n{c.yaw_rate:+.2f}\n"
        f"{speed_world[0]:+.2f}, {speed_world[1]:+.2f}\n{mode} {phase}{' PAUSED' if keys.paused else ''}\n"
        f"{time_s:.1f} ({real_time_factor:.2f}x real time)\n{note}"
    )
    return labels, values


def glfw_display_error() -> str:
    """Why no viewer window can open here ("" if one can): no display, or GLFW cannot start."""
    import os

    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "teleop needs a display (no DISPLAY set): run it on a desktop or under xvfb-run"
    try:
        import glfw
    except ImportError:
        return "teleop needs glfw (pip install glfw)"
    with warnings.catch_warnings():  # glfw warns as well as failing: one line is enough
        warnings.simplefilter("ignore")
        ok = glfw.init()
    if not ok:
        return f"teleop needs a display: GLFW cannot initialise on DISPLAY={os.environ.get('DISPLAY')!r}"
    glfw.terminate()
    return ""


def teleop_main(config: ScenarioConfig, max_wall_s: float = math.inf) -> int:
    """``rollwalk teleop``: the display is checked before anything is built (DependencyError:
    the CLI's one line and exit 2)."""
    why = glfw_display_error()
    if why:
        raise DependencyError(why)
    with Session(config, record=False) as session:
        run_teleop(session, max_wall_s)
    return 0


def run_teleop(session: Session, max_wall_s: float = math.inf) -> None:
    """Open the viewer on ``session`` (MuJoCo) and run it in real time until the window closes
    (or ``max_wall_s`` [s] of wall time). Falls are shown, not fatal: Enter resets."""
    try:
        import mujoco
        import mujoco.viewer
    except ImportError as exc:  # pragma: no cover - mujoco is a dependency
        raise DependencyError(f"teleop needs mujoco's viewer: {exc}") from None
    session.reset()
    sim = session.loop.sim
    keys = TeleopKeys(stepping=session.scenario.name.startswith("hybrid"))
    note = "7/9 hybrid step" if keys.stepping else ""
    start = time.perf_counter()
    threads_before = set(threading.enumerate())
    viewer = mujoco.viewer.launch_passive(
        sim.mj_model, sim.mj_data, key_callback=keys.press, show_left_ui=False, show_right_ui=False
    )
    try:
        _drive(viewer, session, keys, note, start, max_wall_s)
    finally:
        viewer.close()
        # let the viewer's thread take its window down before the interpreter exits: exiting
        # while it still swaps buffers crashed under Xvfb (GLXBadDrawable, a segfault)
        for thread in set(threading.enumerate()) - threads_before:
            thread.join(timeout=5.0)


def _drive(viewer, session: Session, keys: TeleopKeys, note: str, start: float, max_wall_s: float) -> None:
    """The real-time loop of :func:`run_teleop` until the window closes or ``max_wall_s``."""
    import mujoco

    sim = session.loop.sim
    dt = session.config.timing.control_dt
    obs = None
    base = mujoco.mj_name2id(sim.mj_model, mujoco.mjtObj.mjOBJ_BODY, session.loop.robot.base_frame_name)
    with viewer.lock():  # follow the robot, from the same side as the offscreen renders
        viewer.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        viewer.cam.trackbodyid = base
        viewer.cam.distance, viewer.cam.azimuth, viewer.cam.elevation = 3.0, 135.0, -15.0
    clock = time.perf_counter()
    lag_s = running_s = 0.0  # [s] simulated time owed to the wall clock; wall time run since reset
    while viewer.is_running() and clock - start < max_wall_s:
        # no lock while stepping: the passive viewer reads the model and data in sync() only
        for event in keys.apply(session):
            note = event.replace("_", " ")
            if event == "reset":
                obs, lag_s, running_s = None, 0.0, 0.0
        now = time.perf_counter()
        if not keys.paused and not session.done:
            lag_s, running_s = lag_s + now - clock, running_s + now - clock
            # real time: as many ticks as the wall clock advanced, whatever sync() costs
            for _ in range(min(int(lag_s / dt), MAX_TICKS_PER_SYNC)):
                obs = session.step(keys.command)
                lag_s -= dt
                if obs.done:
                    note = f"fell: {obs.fall_reason or obs.error} (Enter: reset)"
                    break
            lag_s = min(lag_s, MAX_TICKS_PER_SYNC * dt)  # slower than real time: no catching up
        clock = now
        speed = (0.0, 0.0) if obs is None else to_yaw_frame(obs.q[3:7], obs.com_velocity_world)
        mode = obs.mode if obs is not None else "ROLL"
        phase = obs.phase if obs is not None else "DS"
        rtf = session.time_s / running_s if running_s > 0 else math.nan
        labels, values = overlay(keys, speed, mode, phase, note, session.time_s, rtf)
        font, where = mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT
        viewer.set_texts((font, where, labels, values))
        viewer.sync()
        pause = REAL_TIME_SLICE_S - (time.perf_counter() - now)
        if pause > 0:
            time.sleep(pause)
