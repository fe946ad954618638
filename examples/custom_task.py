"""A whole-body-control task defined outside ``rollwalk.wbc``, put in the stack by config.

The task damps the centroidal angular momentum ``k_G = A_G,ang(q) q̇`` (Pinocchio's centroidal
map, ``computeCentroidalMapTimeVariation`` also gives ``Ȧ_G``): ``k̇_G = −d k_G``, i.e. the
rows ``A_G,ang q̈ = −d A_G,ang q̇ − Ȧ_G,ang q̇`` (divided by the total mass, so that they are
in m²/s², the size of the other tasks' accelerations). It needs no compiled kernel: the
assembler runs its Python ``rows``. Registering the class makes ``WBCConfig`` accept its name;
a level and a weight in the config put it in the stack. Then the ``stand`` scenario runs in
closed loop (MuJoCo) and the script prints pass/fail and writes a figure of ``k_G``.

Run: ``python examples/custom_task.py [out_dir]`` (default ``/tmp/rollwalk_custom_task``).
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from rollwalk.loop import run_scenario  # noqa: E402
from rollwalk.references import TaskReferences  # noqa: E402
from rollwalk.robot import RobotModel  # noqa: E402
from rollwalk.scenarios import get_scenario  # noqa: E402
from rollwalk.wbc import StackTask, WholeBodyController, register_task  # noqa: E402


@register_task
class AngularMomentumDamping(StackTask):
    """``A_G,ang q̈ / m = −(d A_G,ang q̇ + Ȧ_G,ang q̇) / m`` (3 rows) [m²/s²]."""

    name = "angular_momentum"
    size = 3
    damping = 5.0  # [1/s] d

    def __init__(self, robot: RobotModel) -> None:
        self.model = robot.pin_model
        self.data = self.model.createData()  # its own: the controller's pin.Data stays untouched
        self.mass = robot.total_mass

    @classmethod
    def build(cls, robot, config):
        return [cls(robot)]

    def momentum(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``k_G`` (3,) [N m s] at ``(q, v)``."""
        return pin.computeCentroidalMap(self.model, self.data, q)[3:6] @ v

    def rows(self, config, refs, A, b) -> None:
        q, v = config.q, config.v
        dAg = pin.computeCentroidalMapTimeVariation(self.model, self.data, q, v)
        Ag = self.data.Ag[3:6]
        A[:, : config.nv] = Ag / self.mass
        b[:] = -(self.damping * (Ag @ v) + dAg[3:6] @ v) / self.mass


out = Path(sys.argv[1] if len(sys.argv) > 1 else "/tmp/rollwalk_custom_task")
scenario = get_scenario("stand")
config = scenario.defaults()
config.duration_s = 2.5
config.sim = "mujoco"
for levels in (config.wbc.levels, config.wbc.single_support_levels):
    levels["angular_momentum"] = 2  # below the tracking tasks, beside the regularisation
for weights in (config.wbc.weights, config.wbc.single_support_weights):
    weights["angular_momentum"] = 0.1

# the double-support problem of this config, level by level (what the closed loop's WBC builds)
assembler = WholeBodyController(RobotModel.default(), config.wbc).assembler
entries = assembler.entries(assembler.pattern(TaskReferences()))
for level in sorted({e.level for e in entries}):
    print(f"level {level}: {', '.join(e.task.label for e in entries if e.level == level)}")

result = run_scenario(scenario, config, out_dir=out)
metrics = result.metrics
log = result.log
task = AngularMomentumDamping(RobotModel.default())
time = log["time"][:, 0]
momentum = np.array([task.momentum(q, v) for q, v in zip(log["q_true"], log["v_true"], strict=True)])

figure, axes = plt.subplots(figsize=(7, 3))
for k, axis in enumerate("xyz"):
    axes.plot(time, momentum[:, k], lw=0.8, label=f"$k_{{G,{axis}}}$")
axes.set_xlabel("time [s]")
axes.set_ylabel("centroidal angular momentum [N m s]")
axes.set_title("stand with the angular-momentum damping task (level 2)")
axes.legend()
figure.tight_layout()
figure_path = out / "angular_momentum.png"
figure.savefig(figure_path, dpi=120)

print(f"stand [{config.sim}] {'PASSED' if metrics['success'] else 'FAILED'}")
print(f"  qp failures {metrics['qp_failures']}, CoM drift {metrics['com_drift']:.4f} m")
print(f"  max |k_G| = {np.abs(momentum).max():.4f} N m s")
print(f"  figure {figure_path}")
