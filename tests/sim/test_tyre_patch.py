"""A flat tyre's contact patch (``[wheels] contact = "patch"``): one contact point per tyre whose
pivot moment about the normal is bounded by μ·(w/4)·f_n, in both simulators, judged from the
simulators' own contact forces. The shipped robot (flat 4 cm tyres) with a patch spec, so no
third-party package is needed; the shipped spec keeps MuJoCo's two-rim cylinder."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from rollwalk.robot.model import RobotModel
from rollwalk.robot.spec import DEFAULT_ROBOT, load_spec
from rollwalk.sim.backend import SimConfig

SHIPPED_SPEC = Path(load_spec(DEFAULT_ROBOT).source)
FRICTION = 0.8
YAW_RATE = 2.0  # [rad/s] the robot spun about the vertical at rest: its tyres pivot


def robot_with(tmp_path: Path, wheels_line: str) -> RobotModel:
    """The shipped robot with one more line in its spec's ``[wheels]`` table."""
    text = SHIPPED_SPEC.read_text().replace('"../assets/', f'"{SHIPPED_SPEC.parent.parent}/assets/')
    path = tmp_path / f"robot{abs(hash(wheels_line))}.toml"
    path.write_text(text.replace("[wheels]", f"[wheels]\n{wheels_line}"))
    return RobotModel.from_spec(path)


def patch_robot(tmp_path: Path) -> RobotModel:
    return robot_with(tmp_path, 'contact = "patch"')


def spun(backend_cls, robot: RobotModel, steps: int = 10):  # noqa: ANN001, ANN201
    backend = backend_cls(robot, config=SimConfig(friction=FRICTION))
    v = np.zeros(robot.nv)
    v[5] = YAW_RATE  # the base's angular velocity about its z (upright: the vertical)
    backend.reset(robot.nominal_configuration(), v)
    backend.set_torques(np.zeros(robot.num_actuated))
    backend.step(steps)
    return backend


def test_mujoco_patch_carries_the_pivot_moment_of_a_uniform_line(tmp_path: Path) -> None:
    from rollwalk.sim.mujoco_backend import MujocoBackend

    robot = patch_robot(tmp_path)
    arm = robot.tyre_pivot_arm
    assert arm == pytest.approx(0.25 * robot.wheel_width)
    backend = spun(MujocoBackend, robot, steps=40)
    m, d = backend.mj_model, backend.mj_data
    tyre_bodies = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in robot.wheel_body_names}
    for _ in range(20):  # the unactuated robot bounces on its stiff contacts: the next tick in touch
        if d.ncon == 2:
            break
        backend.step()
    tyre_contacts = [
        k
        for k in range(d.ncon)
        if {m.geom_bodyid[d.contact[k].geom1], m.geom_bodyid[d.contact[k].geom2]} & tyre_bodies
    ]
    assert len(tyre_contacts) == d.ncon == 2  # one point per tyre (the cylinder: two rims each)
    force = np.zeros(6)
    for k in tyre_contacts:
        contact = d.contact[k]
        assert contact.dim == 4 and contact.friction[2] == pytest.approx(FRICTION * arm)
        mujoco.mj_contactForce(m, d, k, force)
        fn, torsion = force[0], force[3]  # [N], [N m] in the contact frame
        assert fn > 10.0
        # sliding in pivot: the moment sits on the friction ellipsoid's boundary, μ (w/4) f_n
        # when the tangential forces are small (free wheels roll: no longitudinal force)
        tangential = np.hypot(force[1], force[2]) / FRICTION
        bound = FRICTION * arm * np.sqrt(max(fn**2 - tangential**2, 0.0))
        assert abs(torsion) == pytest.approx(bound, rel=0.1)
        assert abs(torsion) <= FRICTION * arm * fn * 1.01


def test_mujoco_rims_are_the_default(tmp_path: Path) -> None:
    from rollwalk.sim.mujoco_backend import MujocoBackend

    backend = spun(MujocoBackend, RobotModel.default())
    d = backend.mj_data
    assert all(d.contact[k].dim == 3 for k in range(d.ncon)) and backend.mj_model.npair == 0


@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_the_patch_takes_mu_w_over_4_of_yaw_momentum_per_newton(tmp_path: Path, sim: str) -> None:
    """The robot spun on its tyres loses angular momentum about the vertical through the tyres'
    pivot moments: with the patch at μ (w/4) ∫ Σ f_n dt more than with a round tyre (the same
    sphere, no pivot friction), the rest of the contact (tangential forces) being the same.
    PyBullet reports no torsional contact force; this is how its spinning friction is checked."""
    import pinocchio as pin

    from rollwalk.sim import make_backend

    patch = patch_robot(tmp_path)
    round_ = robot_with(tmp_path, 'profile = "round"')
    steps, loss, impulse = 30, {}, 0.0
    for label, robot in (("patch", patch), ("round", round_)):
        backend = make_backend(sim, robot, config=SimConfig(friction=FRICTION))
        v = np.zeros(robot.nv)
        v[5] = YAW_RATE
        backend.reset(robot.nominal_configuration(), v)
        backend.set_torques(np.zeros(robot.num_actuated))
        momentum = []
        for k in range(steps + 1):
            q, v = backend.ground_truth()
            momentum.append(pin.computeCentroidalMomentum(robot.pin_model, robot.data, q, v).angular[2])
            if k < steps:
                backend.step()
                if label == "patch":
                    impulse += sum(c.normal_force for c in backend.contacts()) * backend.physics_dt
        loss[label] = momentum[0] - momentum[-1]  # [N m s]
        backend.close()
    # the robot's CoM barely moves in 30 ms: the momentum about the CoM is the one about the tyres' midpoint
    assert loss["patch"] - loss["round"] == pytest.approx(FRICTION * patch.tyre_pivot_arm * impulse, rel=0.15)
