"""rollwalk's controller and Upkie's own MPC balancer side by side, on the same URDF in PyBullet.

Both controllers drive Upkie (``upkie-description``) in rollwalk's PyBullet backend (the URDF as
:mod:`rollwalk.robot.urdf_merge` merges it, 1 ms physics, the same sensor noise) from rest, with
a step of the forward command at 0.5 s to each of :data:`SPEEDS`:

* **rollwalk**: the ``rolling`` scenario with the robot ``upkie`` and the command as a step
  (``command.ramp_acceleration = 0``): estimator, Cart-LIPM planner and WBC at 1 kHz, torques;
  and once more with the scenario's own 2 m/s² ramp of the command.
* **Upkie's MPCBalancer** (``upkie.controllers.MPCBalancer``, qpmpc + ProxQP on a wheeled
  inverted pendulum, the package's defaults but the pendulum length, which is this model's CoM
  height above the axles) at 200 Hz, as on Upkie's spine: its ground-velocity output goes to
  the wheels through a velocity servo ``τ = k_v (ω* − ω)`` and the legs are held at the nominal
  pose by a joint PD (gains below), both at the physics rate as in the drives (at 200 Hz the
  wheel servo went unstable whenever a wheel unloaded); it reads the IMU's pitch and pitch rate
  and the wheel odometry.

The same figures from the same channels for both (the simulator's CoM velocity and base pitch):
rise time to 90 % of v* after the step, the steady error (mean |v − v*| over the last
:data:`STEADY_S`), the largest |pitch|, and the controller's time per control tick (rollwalk:
estimator + planner + WBC; Upkie: ``MPCBalancer.step``), median, on this machine.

Run: ``python benchmarks/peer_upkie.py`` (needs ``pip install 'rollwalk[peer]'``).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

SPEEDS = (1.0, 0.5)  # [m/s] v* of the step commands
STEP_S = 0.5  # [s] time of the step
DURATION_S = 6.0  # [s]
STEADY_S = 2.0  # [s] window at the end for the steady error
PEER_DT = 0.005  # [s] Upkie's spine runs its agents at 200 Hz
LEG_KP = 20.0  # [N m/rad] the balancer's leg servo
LEG_KD = 0.5  # [N m s/rad]
WHEEL_KV = 1.0  # [N m s/rad] the balancer's wheel velocity servo
RAMP = 2.0  # [m/s²] the rolling scenario's own command ramp, for a third row (rollwalk only)


def figures(time_s: np.ndarray, speed: np.ndarray, pitch: np.ndarray, target: float) -> dict[str, float]:
    """Rise time [s] after the step (NaN if never), steady error [m/s], max |pitch| [rad]."""
    after = time_s >= STEP_S
    reached = np.nonzero(after & (speed >= 0.9 * target))[0]
    rise = float(time_s[reached[0]] - STEP_S) if reached.size else float("nan")
    steady = time_s >= time_s[-1] - STEADY_S
    return {
        "rise_time_s": rise,
        "steady_error": float(np.mean(np.abs(speed[steady] - target))),
        "final_speed": float(np.mean(speed[steady])),
        "max_pitch_rad": float(np.max(np.abs(pitch))),
    }


def run_rollwalk(target: float, duration_s: float, ramp: float = 0.0) -> dict[str, Any]:
    from rollwalk.loop import ClosedLoop
    from rollwalk.scenarios import get_scenario

    scenario = get_scenario("rolling")
    config = scenario.defaults()
    config.robot, config.sim, config.duration_s = "upkie", "pybullet", duration_s
    config.command.speed, config.command.start_s, config.command.ramp_acceleration = target, STEP_S, ramp
    loop = ClosedLoop(config, scenario=scenario)
    try:
        tick_log = loop.run()
        loop.derive_truth(tick_log)
        fell = bool(loop.fall_reason)
    finally:
        loop.close()
    log = tick_log.as_dict()
    out = figures(log["time"][:, 0], log["com_velocity_true"][:, 0], log["base_rpy_true"][:, 1], target)
    tick_us = log["estimator_us"][:, 0] + log["planner_us"][:, 0] + log["wbc_us"][:, 0]
    out["controller_us"] = float(np.median(tick_us))
    out["fell"] = fell
    return out


def run_upkie_balancer(target: float, duration_s: float) -> dict[str, Any]:
    try:
        from upkie.controllers import MPCBalancer
    except ImportError:
        raise SystemExit("the peer benchmark needs Upkie's package: pip install 'rollwalk[peer]'") from None
    import pinocchio as pin

    from rollwalk.robot.catalog import robot_model
    from rollwalk.sim import make_backend
    from rollwalk.sim.backend import SimConfig
    from rollwalk.sim.terrain import Terrain

    robot = robot_model("upkie")
    q0 = robot.nominal_configuration()
    com_height = float(robot.com_position_world(q0)[2]) - robot.wheel_radius  # above the axles
    balancer = MPCBalancer(leg_length=com_height)
    sim = make_backend("pybullet", robot, Terrain.flat(), SimConfig(physics_dt=0.001))
    wheels = list(robot.wheel_joint_indices)
    legs = [i for i in range(robot.num_actuated) if i not in wheels]
    nominal = robot.nominal_joint_positions()
    data = robot.pin_model.createData()
    pin.framesForwardKinematics(robot.pin_model, data, q0)
    forward = np.array([np.sign(data.oMf[f].rotation[1, 1]) for f in robot.wheel_frame_ids])  # +x per +rad
    substeps = round(PEER_DT / sim.physics_dt)
    times, speeds, pitches, solve_us = [], [], [], []
    try:
        sim.reset(q0, np.zeros(robot.nv))
        t = 0.0
        while t < duration_s - 1e-9:
            s = sim.read_sensors()
            rotation = pin.Quaternion(s.imu_quaternion_xyzw).toRotationMatrix()
            pitch = float(np.arctan2(rotation[0, 2], rotation[2, 2]))  # about world y, + leaning forward
            wheel_angle, wheel_rate = s.joint_position[wheels], s.joint_velocity[wheels]
            observation = {
                "floor_contact": {"contact": True},
                "base_orientation": {"pitch": pitch, "angular_velocity": s.imu_gyro_base},
                "wheel_odometry": {
                    "position": float(robot.wheel_radius * np.mean(forward * wheel_angle)),
                    "velocity": float(robot.wheel_radius * np.mean(forward * wheel_rate)),
                },
            }
            command = target if t >= STEP_S else 0.0
            start = time.perf_counter()
            ground_velocity = balancer.step(command, observation, PEER_DT)
            solve_us.append(1e6 * (time.perf_counter() - start))
            wheel_target = forward * ground_velocity / robot.wheel_radius  # [rad/s]
            for _ in range(substeps):  # the servos run at the physics rate (moteus: in the drive)
                joints = sim.read_sensors()
                tau = np.zeros(robot.num_actuated)
                tau[legs] = (
                    LEG_KP * (nominal[legs] - joints.joint_position[legs])
                    - LEG_KD * joints.joint_velocity[legs]
                )
                tau[wheels] = WHEEL_KV * (wheel_target - joints.joint_velocity[wheels])
                sim.set_torques(tau)
                sim.step(1)
                q, v = sim.ground_truth()
                t += sim.physics_dt
                times.append(t)
                pin.centerOfMass(robot.pin_model, data, q, v)
                speeds.append(float(data.vcom[0][0]))  # [m/s] world x
                pitches.append(float(pin.rpy.matrixToRpy(pin.Quaternion(q[3:7]).toRotationMatrix())[1]))
            if abs(pitches[-1]) > 1.0:
                break
    finally:
        sim.close()
    out = figures(np.array(times), np.array(speeds), np.array(pitches), target)
    out["controller_us"] = float(np.median(solve_us))
    out["fell"] = bool(abs(pitches[-1]) > 1.0)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=DURATION_S, help="[s] each run")
    args = parser.parse_args(argv)
    rows = []
    for target in SPEEDS:
        rows.append(("rollwalk WBC", target, run_rollwalk(target, args.duration)))
        rows.append((f"rollwalk, {RAMP:g} m/s² ramp", target, run_rollwalk(target, args.duration, RAMP)))
        rows.append(("Upkie MPCBalancer", target, run_upkie_balancer(target, args.duration)))
    print(f"Upkie in PyBullet, step 0 → v* at {STEP_S} s, {args.duration:g} s, seed 0")
    print(
        "controller                v* [m/s]  rise 90% [s]  steady err [m/s]  final v [m/s]  "
        "max |pitch| [rad]  tick [µs]  fell"
    )
    for name, target, r in rows:
        print(
            f"{name:<25} {target:8.2f}  {r['rise_time_s']:12.2f}  {r['steady_error']:16.3f}  "
            f"{r['final_speed']:13.3f}  {r['max_pitch_rad']:17.3f}  {r['controller_us']:9.0f}  {r['fell']}"
        )


if __name__ == "__main__":
    main()
