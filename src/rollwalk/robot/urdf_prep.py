"""A URDF as all three loaders (Pinocchio, MuJoCo's MjSpec, PyBullet) need it, written once to a cache.

Third-party URDFs differ from the shipped one in three ways that matter here:

* wheel joints declared ``revolute`` without position limits (Upkie, Cookie): Pinocchio reads
  zero limits (``lower = upper = 0``) and MuJoCo/PyBullet would lock or limit them; they become
  ``continuous`` (as the shipped wheels are; Pinocchio then stores them as (cos θ, sin θ));
* links fixed to the root: MuJoCo's URDF importer fuses static bodies into the world when the
  root has no joint yet (Upkie lost 2.8 of its 5.34 kg); ``<mujoco><compiler
  fusestatic="false"/></mujoco>`` keeps them as bodies (the free joint is added afterwards);
* visual meshes under ``package://`` paths that no loader here can resolve: those visuals are
  dropped (both simulators draw the collision geometry).

A spec's payloads (:class:`rollwalk.robot.spec.Payload`) are added as links on fixed joints,
and the tyre of a round profile (``[wheels] profile = "round"``, :mod:`rollwalk.robot.spec`)
becomes a sphere of the collision cylinder's radius.

A URDF that needs none of this (the shipped one) is used as it is.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

from rollwalk.errors import ConfigError
from rollwalk.robot.spec import Payload


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "rollwalk" / "urdf"


def add_payload(root: ET.Element, payload: Payload, path: Path) -> None:
    """A link ``payload.name`` on a fixed joint to ``payload.parent`` (its frame at the CoM)."""
    links = {link.get("name") for link in root.iter("link")}
    if payload.parent not in links:
        raise ConfigError(f"payload {payload.name!r}: URDF {path} has no link {payload.parent!r}")
    if payload.name in links:
        raise ConfigError(f"payload {payload.name!r}: URDF {path} already has a link of that name")
    link = ET.SubElement(root, "link", name=payload.name)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(payload.mass))
    ixx, iyy, izz = (repr(v) for v in payload.inertia)
    ET.SubElement(inertial, "inertia", ixx=ixx, iyy=iyy, izz=izz, ixy="0", ixz="0", iyz="0")
    if payload.box:
        collision = ET.SubElement(link, "collision")
        ET.SubElement(collision, "origin", xyz="0 0 0", rpy="0 0 0")
        geometry = ET.SubElement(collision, "geometry")
        ET.SubElement(geometry, "box", size=" ".join(repr(v) for v in payload.box))
    joint = ET.SubElement(root, "joint", name=f"{payload.name}_fixed", type="fixed")
    ET.SubElement(joint, "origin", xyz=" ".join(repr(v) for v in payload.com), rpy="0 0 0")
    ET.SubElement(joint, "parent", link=payload.parent)
    ET.SubElement(joint, "child", link=payload.name)


def round_tyre(root: ET.Element, link_name: str, path: Path) -> None:
    """The collision cylinder of link ``link_name`` replaced by a sphere of its radius, at the
    same origin: a crowned tread touches flat ground at one point, where a cylinder would put
    it on its two rims (MuJoCo)."""
    link = next((k for k in root.iter("link") if k.get("name") == link_name), None)
    cylinders = [] if link is None else link.findall("collision/geometry/cylinder")
    if len(cylinders) != 1:
        raise ConfigError(
            f"URDF {path}: a round tyre needs one collision cylinder on link {link_name!r}, "
            f"found {len(cylinders)}"
        )
    geometry = link.find("collision/geometry")
    radius = cylinders[0].get("radius")
    geometry.remove(cylinders[0])
    ET.SubElement(geometry, "sphere", radius=radius)


def prepared_urdf(
    path: Path,
    wheel_joints: Sequence[str],
    payloads: Sequence[Payload] = (),
    round_tyre_links: Sequence[str] = (),
) -> Path:
    """``path`` itself when it needs no change, else the path of the patched copy."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ConfigError(f"malformed URDF {path}: {exc}") from None
    changed = bool(payloads) or bool(round_tyre_links)
    for payload in payloads:
        add_payload(root, payload, path)
    for link in round_tyre_links:
        round_tyre(root, link, path)
    joints = {j.get("name"): j for j in root.iter("joint")}
    for name in wheel_joints:
        joint = joints.get(name)
        if joint is None:
            raise ConfigError(f"URDF {path} has no joint named {name!r}")
        if joint.get("type") == "revolute":
            joint.set("type", "continuous")
            limit = joint.find("limit")
            if limit is not None:
                limit.attrib.pop("lower", None)
                limit.attrib.pop("upper", None)
            changed = True
    if any(j.get("type") == "fixed" for j in joints.values()) and root.find("mujoco") is None:
        mujoco = ET.Element("mujoco")
        ET.SubElement(mujoco, "compiler", fusestatic="false")
        root.insert(0, mujoco)
        changed = True
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            if visual.find("geometry/mesh") is not None:
                link.remove(visual)
                changed = True
    if not changed:
        return path
    return cached_urdf(ET.tostring(root, encoding="unicode"), path.stem)


def cached_urdf(text: str, stem: str) -> Path:
    """The path of ``text`` written once to the cache as ``{stem}-{digest}.urdf`` (the digest of
    the text: a changed URDF gets a new file), written atomically (parallel sweep workers)."""
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    out = cache_dir() / f"{stem}-{digest}.urdf"
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out.parent, suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, out)
    return out
