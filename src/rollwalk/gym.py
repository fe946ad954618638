"""A Gymnasium environment over a :class:`rollwalk.Session`: ``rollwalk/WheeledBiped-v0``.

Importing this module registers the id (``pip install "rollwalk[gym]"``)::

    import gymnasium as gym
    import rollwalk.gym  # noqa: F401

    env = gym.make("rollwalk/WheeledBiped-v0", render_mode="rgb_array")

**Action** (float32, 3): the command ``[v_x*, v_y*, yaw_rate]`` ([m/s], [m/s], [rad/s]; the
velocity in the robot's heading frame) held for one agent step (``agent_rate_hz``, default
50 Hz: 20 control ticks at 1 kHz); the motion planner and the whole-body controller run below
it every tick.

**Observation** (float32, :data:`OBSERVATION_SIZE` = 40), the *estimated* state
(:data:`OBSERVATION_LAYOUT`, names → slices):

====== ========================= ==================================================
slice  name                      content
====== ========================= ==================================================
0:3    com_velocity_world        CoM velocity [m/s], world axes
3      com_height                CoM height above the world origin [m]
4:8    base_quaternion_xyzw      base orientation (unit quaternion, x y z w)
8:11   base_angular_velocity     base angular velocity [rad/s], world axes
11:21  leg_joint_positions       hip roll, hip pitch, hip yaw, knee, ankle roll [rad];
                                 left then right
21:33  joint_velocities          the 12 actuated joints' velocities [rad/s] (each leg's
                                 five, then its wheel); left then right
33:35  wheel_contact_planned     1 where the gait counts on the wheel (left, right)
35:38  last_action               the command of the last step [m/s, m/s, rad/s]
38:40  target_velocity           the episode's target [v_x, v_y] [m/s]
====== ========================= ==================================================

**Reward** per agent step: ``tracking_weight · exp(−‖v_xy − v_target‖² / tracking_sigma²)``
(the estimated CoM velocity at the end of the step, in the heading frame of the estimated base
yaw, as the target and the command are) ``− effort_weight · mean over the step's
ticks of mean_j (τ_j / τ_max,j)²``. The target is drawn per episode from ``target_vx_range`` ×
``target_vy_range`` (the environment's seeded generator).

**Episode end**: terminated when the robot falls (or the controller raises); truncated after
``episode_duration_s``. ``reset(seed=s)`` seeds the target and the sensor noise: the same seed
and actions give the same trajectory.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rollwalk.errors import ConfigError, DependencyError

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError:  # pragma: no cover - the optional extra
    raise DependencyError('the Gymnasium environment needs gymnasium: pip install "rollwalk[gym]"') from None

from rollwalk.rotations import to_yaw_frame
from rollwalk.session import Command, Observation, Session

ENV_ID = "rollwalk/WheeledBiped-v0"

OBSERVATION_LAYOUT: dict[str, slice] = {
    "com_velocity_world": slice(0, 3),
    "com_height": slice(3, 4),
    "base_quaternion_xyzw": slice(4, 8),
    "base_angular_velocity": slice(8, 11),
    "leg_joint_positions": slice(11, 21),
    "joint_velocities": slice(21, 33),
    "wheel_contact_planned": slice(33, 35),
    "last_action": slice(35, 38),
    "target_velocity": slice(38, 40),
}
OBSERVATION_SIZE = 40


class WheeledBipedEnv(gym.Env):
    """Velocity commands in, estimated state out (module docstring).

    Args:
        scenario: the registered scenario whose arena and configuration are used ("stand": flat
            ground; its supervisor's command is replaced by the action).
        sim: "mujoco" or "pybullet".
        agent_rate_hz: agent steps per second (the control rate must be a multiple).
        episode_duration_s: [s] truncation.
        max_action: (|v_x*|, |v_y*|, |yaw rate|) bounds of the action box [m/s, m/s, rad/s].
        target_vx_range, target_vy_range: [m/s] where each episode's target is drawn from.
        tracking_weight, tracking_sigma, effort_weight: the reward's terms (module docstring).
        overrides: dotted config keys → values (:class:`rollwalk.Session`).
        render_mode: None or "rgb_array".
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        scenario: str = "stand",
        sim: str = "mujoco",
        agent_rate_hz: float = 50.0,
        episode_duration_s: float = 10.0,
        max_action: tuple[float, float, float] = (1.5, 0.3, 1.0),
        target_vx_range: tuple[float, float] = (0.0, 1.0),
        target_vy_range: tuple[float, float] = (0.0, 0.0),
        tracking_weight: float = 1.0,
        tracking_sigma: float = 0.25,
        effort_weight: float = 0.1,
        overrides: dict[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.session = Session(scenario, sim=sim, overrides=overrides, record=False)
        dt = self.session.config.timing.control_dt
        ticks = 1.0 / (float(agent_rate_hz) * dt) if agent_rate_hz > 0 else math.nan
        if not (math.isfinite(ticks) and abs(ticks - round(ticks)) < 1e-9 and round(ticks) >= 1):
            raise ConfigError(f"agent_rate_hz={agent_rate_hz} must divide the control rate {1.0 / dt:g} Hz")
        self.ticks_per_step = int(round(ticks))
        if not (episode_duration_s > 0 and math.isfinite(episode_duration_s)):
            raise ConfigError(f"episode_duration_s must be a finite number > 0, got {episode_duration_s}")
        self.max_steps = int(math.ceil(episode_duration_s / (self.ticks_per_step * dt) - 1e-9))
        high = np.asarray(max_action, dtype=np.float32)
        if high.shape != (3,) or not np.all(high > 0):
            raise ConfigError(f"max_action must be 3 numbers > 0, got {max_action!r}")
        self.action_space = spaces.Box(-high, high, dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBSERVATION_SIZE,), dtype=np.float32)
        self.target_vx_range, self.target_vy_range = tuple(target_vx_range), tuple(target_vy_range)
        self.tracking_weight, self.tracking_sigma = float(tracking_weight), float(tracking_sigma)
        self.effort_weight = float(effort_weight)
        self._target = np.zeros(2)
        self._last_action = np.zeros(3)
        self._steps = 0
        self._obs: Observation | None = None

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        self._target = np.array([rng.uniform(*self.target_vx_range), rng.uniform(*self.target_vy_range)])
        self._obs = self.session.reset(seed=int(rng.integers(2**31 - 1)))
        self._last_action = np.zeros(3)
        self._steps = 0
        return self._vector(self._obs), self._info(self._obs)

    def step(self, action):
        if self._obs is None:
            raise ConfigError("call reset() before step()")
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (3,) or not np.isfinite(action).all():
            raise ConfigError(f"the action must be 3 finite numbers [vx, vy, yaw_rate], got {action!r}")
        high = self.action_space.high.astype(np.float64)
        command = Command.parse(np.clip(action, -high, high))
        limit = self.session.loop.robot.effort_limit
        effort, ticks = 0.0, 0
        while ticks < self.ticks_per_step:
            obs = self.session.step(command)
            effort += float(np.mean((obs.tau / limit) ** 2))
            ticks += 1
            if obs.done:
                break
        self._obs, self._last_action = obs, np.array([command.vx, command.vy, command.yaw_rate])
        self._steps += 1
        error = np.array(to_yaw_frame(obs.q[3:7], obs.com_velocity_world)) - self._target
        tracking = math.exp(-float(error @ error) / self.tracking_sigma**2)
        reward = self.tracking_weight * tracking - self.effort_weight * effort / ticks
        terminated = bool(obs.done)
        truncated = not terminated and self._steps >= self.max_steps
        return self._vector(obs), float(reward), terminated, truncated, self._info(obs)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        video = self.session.config.video
        return self.session.loop.sim.render(video.width, video.height, video.view)

    def close(self) -> None:
        self.session.close()

    # ------------------------------------------------------------------ helpers
    def _vector(self, obs: Observation) -> np.ndarray:
        robot = self.session.loop.robot
        joints = robot.joint_positions(obs.q)
        legs = np.delete(joints, list(robot.wheel_joint_indices))
        out = np.concatenate(
            [
                obs.com_velocity_world,
                obs.com_position_world[2:3],
                obs.q[3:7],
                obs.base_angular_velocity_world,
                legs,
                obs.v[robot.actuated_idx_v],
                obs.wheel_contact_planned.astype(float),
                self._last_action,
                self._target,
            ]
        )
        return out.astype(np.float32)

    def _info(self, obs: Observation) -> dict[str, Any]:
        return {
            "time_s": obs.time_s,
            "mode": obs.mode,
            "phase": obs.phase,
            "target_velocity": self._target.copy(),
            "fall_reason": obs.fall_reason,
            "error": obs.error,
        }


def register() -> None:
    """Register :data:`ENV_ID` with Gymnasium (idempotent; done on import)."""
    if ENV_ID not in gym.envs.registry:
        gym.register(id=ENV_ID, entry_point="rollwalk.gym:WheeledBipedEnv")


register()
