"""Model error of the *simulated* robot (issue 14): the controller keeps its nominal model.

:class:`ModelMismatch` scales link masses and shifts the base's centre of mass; the backends
load :func:`mismatched_urdf` instead of the robot's own URDF, so MuJoCo and PyBullet simulate
the same changed robot. Inertia tensors scale with the mass (the same shapes made of a denser
or lighter material: ``I ∝ m``); the CoM offset moves the base's mass rigidly, its inertia about
its own CoM unchanged.
"""

from __future__ import annotations

import hashlib
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

MAX_MASS_SCALE = 10.0  # accepted range of every scale: (0, MAX_MASS_SCALE]
MAX_COM_OFFSET = 0.2  # [m] per axis


@dataclass
class ModelMismatch:
    """How the simulated robot differs from the controller's model (``mismatch.*``)."""

    mass_scale: float = 1.0  # every link's mass (and inertia) ×
    # per link, on top of mass_scale, by URDF link name: mismatch.body_mass_scale.pelvis=1.3
    body_mass_scale: dict[str, float] = field(default_factory=dict)
    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m] base CoM shift, base frame

    def is_nominal(self) -> bool:
        return (
            self.mass_scale == 1.0
            and all(s == 1.0 for s in self.body_mass_scale.values())
            and all(c == 0.0 for c in self.com_offset)
        )

    def scale_of(self, link: str) -> float:
        return self.mass_scale * self.body_mass_scale.get(link, 1.0)


_LINK = re.compile(r'(<link name="([^"]+)">)(.*?)(</link>)', re.S)
_MASS = re.compile(r'<mass value="([^"]+)"/>')
_INERTIA = re.compile(r'(i[xyz]{2})="([^"]+)"')
_ORIGIN = re.compile(r'<origin xyz="([^"]+)"')


def link_names(urdf_text: str) -> list[str]:
    return [m.group(2) for m in _LINK.finditer(urdf_text)]


def apply_to_urdf(urdf_text: str, mismatch: ModelMismatch, base_link: str) -> str:
    """The URDF text with ``mismatch`` applied to the links' ``<inertial>`` blocks."""
    names = link_names(urdf_text)
    unknown = sorted(set(mismatch.body_mass_scale) - set(names))
    if unknown:
        raise ValueError(f"mismatch.body_mass_scale: unknown link(s) {unknown}; links: {', '.join(names)}")

    def link(m: re.Match) -> str:
        name, body = m.group(2), m.group(3)
        start, end = body.find("<inertial>"), body.find("</inertial>")
        if start < 0:
            return m.group(0)
        inertial = body[start:end]
        s = mismatch.scale_of(name)
        inertial = _MASS.sub(lambda g: f'<mass value="{float(g.group(1)) * s:.9g}"/>', inertial)
        inertial = _INERTIA.sub(lambda g: f'{g.group(1)}="{float(g.group(2)) * s:.9g}"', inertial)
        if name == base_link and any(mismatch.com_offset):

            def shift(g: re.Match) -> str:
                xyz = [float(v) + d for v, d in zip(g.group(1).split(), mismatch.com_offset, strict=True)]
                return '<origin xyz="' + " ".join(f"{v:.9g}" for v in xyz) + '"'

            inertial = _ORIGIN.sub(shift, inertial, count=1)
        return m.group(1) + body[:start] + inertial + body[end:] + m.group(4)

    return _LINK.sub(link, urdf_text)


def mismatched_urdf(urdf_path: Path, mismatch: ModelMismatch | None, base_link: str) -> Path:
    """``urdf_path`` itself when ``mismatch`` is nominal, else a changed copy in the temporary
    directory (named by its content's hash: runs with the same mismatch share it)."""
    if mismatch is None or mismatch.is_nominal():
        return Path(urdf_path)
    text = apply_to_urdf(Path(urdf_path).read_text(encoding="utf-8"), mismatch, base_link)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    out = Path(tempfile.gettempdir()) / f"rollwalk-mismatch-{digest}.urdf"
    if not out.is_file():
        tmp = out.with_suffix(f".{digest}.tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(out)
    return out


def urdf_total_mass(urdf_path: Path) -> float:
    """Sum of the links' masses [kg] in a URDF file."""
    return float(sum(float(v) for v in _MASS.findall(Path(urdf_path).read_text(encoding="utf-8"))))


def simulated_mass(robot, mismatch: ModelMismatch | None) -> float:  # noqa: ANN001 - RobotModel
    """The simulated robot's total mass [kg] (the controller's model's when nominal)."""
    if mismatch is None or mismatch.is_nominal():
        return robot.total_mass
    return urdf_total_mass(mismatched_urdf(robot.urdf_path, mismatch, robot.base_frame_name))
