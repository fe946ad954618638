"""Generate the rollwalk wheeled-biped URDF (``src/rollwalk/robot/assets/wheeled_biped.urdf``).

The robot is COMAN+-like (lower body, docs/robot.md) with a 2-DoF ankle: an ankle
roll joint followed by a continuous wheel joint whose axis is the ankle pitch axis. Every
inertia is computed from the link's primitive shape (solid box or cylinder of the link's
mass), so each tensor is physically valid (positive, triangle inequality) by construction.

Run ``python scripts/generate_urdf.py`` after changing a figure here; the URDF is committed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "src/rollwalk/robot/assets/wheeled_biped.urdf"

WHEEL_RADIUS = 0.08  # [m]
WHEEL_WIDTH = 0.04  # [m]
HIP_OFFSET_Y = 0.11  # [m] hip joints off the waist centre line
THIGH_LENGTH = 0.32  # [m] hip pitch to knee
SHANK_LENGTH = 0.43  # [m] knee to ankle roll
ANKLE_TO_WHEEL = 0.04  # [m] ankle roll axis to wheel axis


@dataclass(frozen=True)
class Box:
    size: tuple[float, float, float]  # full extents [m]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def inertia(self, mass: float) -> tuple[float, float, float]:
        a, b, c = self.size
        return (mass * (b * b + c * c) / 12, mass * (a * a + c * c) / 12, mass * (a * a + b * b) / 12)

    def geometry(self) -> str:
        return f'<box size="{self.size[0]:.4f} {self.size[1]:.4f} {self.size[2]:.4f}"/>'

    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class WheelCylinder:
    radius: float
    length: float
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (math.pi / 2, 0.0, 0.0)  # cylinder axis along y

    def inertia(self, mass: float) -> tuple[float, float, float]:
        axial = mass * self.radius**2 / 2
        radial = mass * (3 * self.radius**2 + self.length**2) / 12
        return (radial, axial, radial)  # expressed in the link frame: axis along y

    def geometry(self) -> str:
        return f'<cylinder radius="{self.radius:.4f}" length="{self.length:.4f}"/>'


def link(name: str, mass: float, shape: Box | WheelCylinder, com: tuple[float, float, float]) -> str:
    ixx, iyy, izz = shape.inertia(mass)
    xyz = " ".join(f"{v:.4f}" for v in shape.xyz)
    rpy = " ".join(f"{v:.6f}" for v in shape.rpy)
    geom = f"""
      <origin xyz="{xyz}" rpy="{rpy}"/>
      <geometry>{shape.geometry()}</geometry>"""
    return f"""
  <link name="{name}">
    <inertial>
      <origin xyz="{com[0]:.4f} {com[1]:.4f} {com[2]:.4f}" rpy="0 0 0"/>
      <mass value="{mass:.4f}"/>
      <inertia ixx="{ixx:.6f}" ixy="0" ixz="0" iyy="{iyy:.6f}" iyz="0" izz="{izz:.6f}"/>
    </inertial>
    <visual>{geom}
    </visual>
    <collision>{geom}
    </collision>
  </link>"""


def joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: tuple[float, float, float],
    axis: tuple[int, int, int],
    effort: float,
    velocity: float,
    lower: float | None = None,
    upper: float | None = None,
) -> str:
    limit = f'<limit effort="{effort}" velocity="{velocity}"'
    if lower is not None:
        limit += f' lower="{lower}" upper="{upper}"'
    limit += "/>"
    return f"""
  <joint name="{name}" type="{kind}">
    <parent link="{parent}"/>
    <child link="{child}"/>
    <origin xyz="{xyz[0]:.4f} {xyz[1]:.4f} {xyz[2]:.4f}" rpy="0 0 0"/>
    <axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>
    {limit}
    <dynamics damping="0.0" friction="0.0"/>
  </joint>"""


def leg(side: str) -> str:
    s = 1.0 if side == "left" else -1.0
    p = side

    # Mirrored limits: (lower, upper) for the left leg; the right leg negates and swaps.
    def lim(lo: float, hi: float) -> tuple[float, float]:
        return (lo, hi) if s > 0 else (-hi, -lo)

    hr_lo, hr_hi = lim(-0.52, 1.66)
    hy_lo, hy_hi = lim(-0.56, 1.57)
    parts = [
        # Hip-roll motor housing (COMAN+ 2.1 kg).
        link(f"{p}_hip_roll_link", 2.1, Box((0.12, 0.10, 0.10), (0.0, 0.0, -0.025)), (0.0, 0.0, -0.025)),
        joint(
            f"{p}_hip_roll",
            "revolute",
            "pelvis",
            f"{p}_hip_roll_link",
            (0.0, s * HIP_OFFSET_Y, -0.05),
            (1, 0, 0),
            250.0,
            8.0,
            hr_lo,
            hr_hi,
        ),
        # Upper thigh (1.6 kg): hip pitch to hip yaw.
        link(f"{p}_upper_thigh", 1.6, Box((0.08, 0.08, 0.12), (0.0, 0.0, -0.06)), (0.0, 0.0, -0.06)),
        joint(
            f"{p}_hip_pitch",
            "revolute",
            f"{p}_hip_roll_link",
            f"{p}_upper_thigh",
            (0.0, 0.0, -0.05),
            (0, 1, 0),
            250.0,
            8.0,
            -1.92,
            1.55,
        ),
        # Lower thigh (1.7 kg): hip yaw to knee.
        link(f"{p}_lower_thigh", 1.7, Box((0.08, 0.08, 0.20), (0.0, 0.0, -0.10)), (0.0, 0.0, -0.10)),
        joint(
            f"{p}_hip_yaw",
            "revolute",
            f"{p}_upper_thigh",
            f"{p}_lower_thigh",
            (0.0, 0.0, -0.12),
            (0, 0, 1),
            100.0,
            8.0,
            hy_lo,
            hy_hi,
        ),
        # Shank (3.7 kg): knee to ankle roll, mass towards the knee motor.
        link(
            f"{p}_shank",
            3.7,
            Box((0.08, 0.08, SHANK_LENGTH - 0.07), (0.0, 0.0, -SHANK_LENGTH / 2)),
            (0.0, 0.0, -0.17),
        ),
        joint(
            f"{p}_knee",
            "revolute",
            f"{p}_lower_thigh",
            f"{p}_shank",
            (0.0, 0.0, -(THIGH_LENGTH - 0.12)),
            (0, 1, 0),
            300.0,
            10.0,
            0.0,
            2.44,
        ),
        # Ankle roll link (1.2 kg) carrying the wheel motor.
        link(
            f"{p}_ankle_link", 1.2, Box((0.05, 0.05, 0.03), (0.0, -s * 0.04, -0.02)), (0.0, -s * 0.03, -0.02)
        ),
        joint(
            f"{p}_ankle_roll",
            "revolute",
            f"{p}_shank",
            f"{p}_ankle_link",
            (0.0, 0.0, -SHANK_LENGTH),
            (1, 0, 0),
            150.0,
            10.0,
            -0.26,
            0.26,
        ),
        # Wheel (1.0 kg): its frame origin is the wheel centre W (paper Fig. 5).
        link(f"{p}_wheel_link", 1.0, WheelCylinder(WHEEL_RADIUS, WHEEL_WIDTH), (0.0, 0.0, 0.0)),
        joint(
            f"{p}_wheel",
            "continuous",
            f"{p}_ankle_link",
            f"{p}_wheel_link",
            (0.0, 0.0, -ANKLE_TO_WHEEL),
            (0, 1, 0),
            60.0,
            80.0,
        ),
    ]
    return "".join(parts)


def main() -> None:
    pelvis = link("pelvis", 3.5, Box((0.16, 0.30, 0.12), (0.0, 0.0, 0.0)), (0.0, 0.0, 0.0))
    urdf = (
        '<?xml version="1.0"?>\n'
        "<!-- Generated by scripts/generate_urdf.py; edit that script, not this file. -->\n"
        '<robot name="rollwalk_wheeled_biped">' + pelvis + leg("left") + leg("right") + "\n</robot>\n"
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(urdf)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
