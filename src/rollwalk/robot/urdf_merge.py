"""A URDF with its fixed joints merged away: each link joined to its parent by a fixed joint
becomes part of the parent, with the exact composite inertia.

PyBullet needs this for URDFs built of many fixed links (Upkie, Cookie): loaded as they are,
their 25–55 fixed links held the wheels nearly still on the ground (0.1 N m spun Upkie's wheel
to 0.25 rad/s in 0.3 s, 28 rad/s in MuJoCo), and PyBullet's own ``URDF_MERGE_FIXED_LINKS``
gets the merged inertias wrong: against Pinocchio's, the joint-space mass matrix of Cookie's
merged model is 5 % off and its gravity torques 0.18 N m (Upkie: 0.4 %, 1.5e-3 N m), which the
controller, planning with Pinocchio's exact model, reads as a disturbance. Here the composite
is computed as Pinocchio would: masses add, the CoM is the mass-weighted mean, the inertia about
it adds each part's rotated inertia and its parallel-axis term (Steiner); the result is written
in its principal axes (an ``<inertial>`` origin with ``rpy``, a diagonal tensor), which is what
PyBullet stores. Collisions and visuals move into the parent's frame; joints whose parent was
merged get their origin re-expressed. The kept links keep their frames, so every frame the
controller reads (the base, the wheel joints' child links) is unchanged.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from rollwalk.robot.urdf_prep import cached_urdf


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: R = R_z(yaw) R_y(pitch) R_x(roll)."""
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _matrix_rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`_rpy_matrix` (pitch in [−π/2, π/2])."""
    pitch = float(np.arcsin(-np.clip(rotation[2, 0], -1.0, 1.0)))
    if abs(np.cos(pitch)) > 1e-9:
        roll = float(np.arctan2(rotation[2, 1], rotation[2, 2]))
        yaw = float(np.arctan2(rotation[1, 0], rotation[0, 0]))
    else:  # gimbal lock: yaw absorbs the roll
        roll = 0.0
        yaw = float(np.arctan2(-rotation[0, 1], rotation[1, 1]))
    return roll, pitch, yaw


def _origin(element: ET.Element | None) -> tuple[np.ndarray, np.ndarray]:
    """(R (3, 3), p (3,)) of an element's ``<origin>`` (identity when absent)."""
    node = None if element is None else element.find("origin")
    if node is None:
        return np.eye(3), np.zeros(3)
    xyz = [float(s) for s in node.get("xyz", "0 0 0").split()]
    rpy = [float(s) for s in node.get("rpy", "0 0 0").split()]
    return _rpy_matrix(*rpy), np.array(xyz)


def _set_origin(element: ET.Element, rotation: np.ndarray, position: np.ndarray) -> None:
    node = element.find("origin")
    if node is None:
        node = ET.Element("origin")
        element.insert(0, node)
    node.set("xyz", " ".join(repr(float(x)) for x in position))
    node.set("rpy", " ".join(repr(float(x)) for x in _matrix_rpy(rotation)))


def _inertial(link: ET.Element) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass [kg], CoM (3,) [m], inertia about the CoM (3, 3) [kg m²]) in the link frame."""
    node = link.find("inertial")
    if node is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    mass = float(node.find("mass").get("value"))
    rotation, com = _origin(node)
    i = node.find("inertia")
    get = lambda key: float(i.get(key, "0")) if i is not None else 0.0  # noqa: E731
    local = np.array(
        [
            [get("ixx"), get("ixy"), get("ixz")],
            [get("ixy"), get("iyy"), get("iyz")],
            [get("ixz"), get("iyz"), get("izz")],
        ]
    )
    return mass, com, rotation @ local @ rotation.T


def composite_inertia(
    parts: list[tuple[float, np.ndarray, np.ndarray]],
) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, CoM and inertia about the CoM of rigidly joined parts, each given as
    (mass, CoM, inertia about its CoM) in one common frame (Steiner's theorem)."""
    mass = sum(m for m, _, _ in parts)
    if mass <= 0.0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, i in parts:
        d = c - com
        inertia += i + m * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def merge_fixed_links(root: ET.Element) -> bool:
    """Merge, in place, every link attached by a fixed joint into its parent; True if any was."""
    links = {link.get("name"): link for link in root.findall("link")}
    joints = root.findall("joint")
    fixed = [j for j in joints if j.get("type") == "fixed"]
    if not fixed:
        return False
    parent_of = {j.find("child").get("link"): j for j in joints}

    def kept_ancestor(name: str) -> tuple[str, np.ndarray, np.ndarray]:
        """The link ``name`` merges into and the pose (R, p) of ``name`` in that link's frame."""
        rotation, position = np.eye(3), np.zeros(3)
        while name in parent_of and parent_of[name].get("type") == "fixed":
            joint = parent_of[name]
            r_joint, p_joint = _origin(joint)
            rotation, position = r_joint @ rotation, r_joint @ position + p_joint
            name = joint.find("parent").get("link")
        return name, rotation, position

    parts: dict[str, list[tuple[float, np.ndarray, np.ndarray]]] = {}
    for name, link in links.items():
        target, rotation, position = kept_ancestor(name)
        mass, com, inertia = _inertial(link)
        parts.setdefault(target, []).append(
            (mass, rotation @ com + position, rotation @ inertia @ rotation.T)
        )
        if target == name:
            continue
        for tag in ("collision", "visual"):
            for element in link.findall(tag):
                moved = copy.deepcopy(element)
                r_elem, p_elem = _origin(element)
                _set_origin(moved, rotation @ r_elem, rotation @ p_elem + position)
                links[target].append(moved)
    for joint in joints:
        if joint.get("type") == "fixed":
            root.remove(joint)
            continue
        parent = joint.find("parent").get("link")
        target, rotation, position = kept_ancestor(parent)
        if target != parent:
            r_joint, p_joint = _origin(joint)
            _set_origin(joint, rotation @ r_joint, rotation @ p_joint + position)
            joint.find("parent").set("link", target)
    for name, link in links.items():
        if name not in parts:
            root.remove(link)
            continue
        for node in link.findall("inertial"):
            link.remove(node)
        mass, com, inertia = composite_inertia(parts[name])
        principal, axes = np.linalg.eigh(inertia)
        if np.linalg.det(axes) < 0.0:
            axes[:, 0] = -axes[:, 0]
        node = ET.SubElement(link, "inertial")
        ET.SubElement(node, "origin")
        _set_origin(node, axes, com)
        ET.SubElement(node, "mass", value=repr(mass))
        ixx, iyy, izz = (repr(max(float(x), 0.0)) for x in principal)
        ET.SubElement(node, "inertia", ixx=ixx, iyy=iyy, izz=izz, ixy="0", ixz="0", iyz="0")
    return True


def merged_urdf(path: Path) -> Path:
    """``path`` itself when it has no fixed joint, else a cached copy with them merged away."""
    root = ET.parse(path).getroot()
    if not merge_fixed_links(root):
        return Path(path)
    return cached_urdf(ET.tostring(root, encoding="unicode"), f"{Path(path).stem}-merged")
