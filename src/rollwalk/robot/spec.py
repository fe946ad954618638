"""Robot specs: what the controller must know of a robot beyond its URDF, in one small TOML file.

A spec names the URDF, the base link, the actuated joints of each leg (the wheel last), the
links whose collision shape is the tyre and the tread's profile (``[wheels] profile``, below),
the wheel radius and tyre width, the nominal posture and the locomotion modes the kinematics
allow (``"roll"``; ``"step"`` needs a lateral leg DOF).

``profile = "flat"`` (the default) keeps the URDF's collision cylinder. ``"round"`` is a
crowned tread, which touches flat ground at one point: the tyre links' collision cylinder
becomes a sphere of its radius in the prepared URDF (both simulators load it). Upkie's tyre
mesh is crowned: its radius falls 0.7–1.3 mm at ±13.5 mm and 2.2–4.3 mm at ±19 mm from the
cylinder's mid-plane (the sphere: 1.9 and 3.7 mm), within 1.6 mm of the sphere across the
40 mm tread, where its URDF's cylinder has sharp edges and MuJoCo puts the contact on them
(docs/robots.md, "Steering").
``contact = "patch"`` (flat tyres only; the default ``"rims"`` is the cylinder as each simulator
collides it) models a flat tread's distributed contact patch: one contact point at the tread's
centre (a sphere of the wheel radius in the prepared URDF) whose pivot moment about the normal
is bounded by that of a uniformly loaded line of the tyre's width ``w`` pivoting about its
centre, ``∫ μ (f/w) |s| ds = μ f w/4`` (:attr:`rollwalk.robot.model.RobotModel.tyre_pivot_arm`;
MuJoCo's torsional friction in an elliptic cone with the sliding friction, PyBullet's spinning
friction). MuJoCo's cylinder puts a level flat tyre's load on its two rims, which stick and slip
in a differential-drive turn (Cookie; docs/robots.md, "Steering"). The point carries no roll
moment: the centre of pressure does not move across the tread.
Optional ``[[payloads]]`` add rigid bodies fixed to a link of the URDF (the torso-heavy
variant: a 15 kg upper body on the shipped robot's pelvis), written into the prepared URDF by
:func:`rollwalk.robot.urdf_prep.prepared_urdf`, so all three loaders see the same model.
Optional ``[planner]``, ``[wbc]`` and ``[fall]`` tables override the values derived from the
robot's size (:func:`rollwalk.scenarios.robot_layer.robot_layer`). The known robots are the files in
``rollwalk/robot/specs/`` (docs/robots.md); ``--robot PATH`` takes any other file.

``urdf`` is a path relative to the spec file, or ``package:MODULE`` for the ``URDF_PATH`` of an
installed Python package (``upkie_description``, ``cookie_description``).
"""

from __future__ import annotations

import importlib
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rollwalk.constants import SIDES
from rollwalk.errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SPECS_DIR = Path(__file__).resolve().parent / "specs"
DEFAULT_ROBOT = "wheeled-biped"
MODES = ("roll", "step")
TYRE_PROFILES = ("flat", "round")
TYRE_CONTACTS = ("rims", "patch")
_KEYS = {
    "name", "summary", "urdf", "base_link", "modes", "wheel_radius", "wheel_width",
    "joints", "wheels", "nominal", "planner", "wbc", "fall", "payloads",
}  # fmt: skip
_PAYLOAD_KEYS = {"name", "parent", "mass", "com", "inertia", "box"}


@dataclass(frozen=True)
class Payload:
    """A rigid body fixed to ``parent``: its CoM at ``com`` in the parent's frame, a diagonal
    inertia about its CoM (axes of the parent), and a box collision of size ``box`` around
    its CoM (none when empty)."""

    name: str
    parent: str
    mass: float  # [kg]
    com: tuple[float, float, float]  # [m] in the parent link's frame
    inertia: tuple[float, float, float]  # [kg m²] ixx, iyy, izz about the CoM
    box: tuple[float, ...] = ()  # [m] collision box size (x, y, z), or ()


@dataclass(frozen=True)
class RobotSpec:
    """One robot: its URDF and what the controller must know of it (module docstring)."""

    name: str
    urdf: str  # a path (relative to ``source``'s folder) or "package:MODULE"
    base_link: str
    leg_joints: tuple[tuple[str, ...], tuple[str, ...]]  # (left, right), each from the waist, wheel last
    wheel_links: tuple[str, str]  # (left, right) links whose collision is the tyre
    wheel_radius: float  # [m]
    wheel_width: float  # [m] tyre width
    nominal: dict[str, float] = field(default_factory=dict)  # [rad] joint → angle; others 0
    modes: tuple[str, ...] = ("roll",)
    summary: str = ""
    planner: dict[str, Any] = field(default_factory=dict)  # overrides of the derived values
    wbc: dict[str, Any] = field(default_factory=dict)
    fall: dict[str, Any] = field(default_factory=dict)
    payloads: tuple[Payload, ...] = ()
    tyre_profile: str = "flat"  # "flat": the URDF's cylinder; "round": a sphere of its radius
    tyre_contact: str = "rims"  # a flat tyre's contact: "rims" (the cylinder) or "patch" (module docstring)
    source: Path | None = None  # the TOML file it came from

    @property
    def actuated_joint_names(self) -> tuple[str, ...]:
        return (*self.leg_joints[0], *self.leg_joints[1])

    @property
    def wheel_joint_names(self) -> tuple[str, str]:
        return (self.leg_joints[0][-1], self.leg_joints[1][-1])

    @property
    def is_default(self) -> bool:
        return self.name == DEFAULT_ROBOT

    def urdf_path(self) -> Path:
        """The URDF file; ConfigError when it (or its package) is missing."""
        if self.urdf.startswith("package:"):
            module = self.urdf.split(":", 1)[1]
            try:
                path = Path(importlib.import_module(module).URDF_PATH)
            except ImportError:
                dist = module.replace("_", "-")
                raise ConfigError(
                    f"robot {self.name!r} needs the Python package {dist!r}: pip install {dist} "
                    "(or pip install 'rollwalk[robots]')"
                ) from None
            except AttributeError:
                raise ConfigError(f"robot {self.name!r}: package {module!r} has no URDF_PATH") from None
        else:
            path = Path(self.urdf)
            if not path.is_absolute() and self.source is not None:
                path = self.source.parent / path
        if not path.is_file():
            raise ConfigError(f"robot {self.name!r}: URDF not found: {path}")
        return path.resolve()

    def supports(self, mode: str) -> bool:
        return mode in self.modes


def _list_of_tables(where: str, data: dict[str, Any]) -> list[dict[str, Any]]:
    value = data.get("payloads", [])
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise ConfigError(f"{where}: payloads must be an array of tables ([[payloads]]), got {value!r}")
    return value


def known_robots() -> dict[str, Path]:
    """Name → spec file of the shipped specs."""
    return {p.stem: p for p in sorted(SPECS_DIR.glob("*.toml"))}


def load_spec(name_or_path: str | Path) -> RobotSpec:
    """A known robot by name, or a spec TOML file by path; ConfigError for anything else."""
    text = str(name_or_path)
    known = known_robots()
    if text in known:
        path = known[text]
    elif text.endswith(".toml") or "/" in text:
        path = Path(text)
        if not path.is_file():
            raise ConfigError(f"robot spec not found: {path}")
    else:
        raise ConfigError(f"unknown robot {text!r}; known: {', '.join(known)} (or a spec .toml path)")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"malformed robot spec {path}: {exc}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read robot spec {path}: {exc.strerror or exc}") from None
    return spec_from_mapping(data, source=path.resolve())


def spec_from_mapping(data: dict[str, Any], source: Path | None = None) -> RobotSpec:
    """Validate a parsed spec; every problem is one ConfigError naming the key."""
    where = f"robot spec {source}" if source else "robot spec"
    unknown = set(data) - _KEYS
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {sorted(unknown)}; allowed: {sorted(_KEYS)}")
    for key in ("name", "urdf", "base_link", "wheel_radius", "wheel_width", "joints", "wheels"):
        if key not in data:
            raise ConfigError(f"{where}: missing key {key!r}")

    def text(key: str, value: Any) -> str:
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{where}: {key} must be a non-empty string, got {value!r}")
        return value

    def length(key: str) -> float:
        value = data[key]
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not (math.isfinite(value) and value > 0)
        ):
            raise ConfigError(f"{where}: {key} must be a number > 0 [m], got {value!r}")
        return float(value)

    def names(key: str, value: Any, count: int | None = None) -> tuple[str, ...]:
        if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
            raise ConfigError(f"{where}: {key} must be a list of names, got {value!r}")
        if count is not None and len(value) != count:
            raise ConfigError(f"{where}: {key} must name {count}, got {len(value)}")
        return tuple(value)

    def table(key: str, allowed: set[str] | None = None) -> dict[str, Any]:
        value = data.get(key, {})
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: [{key}] must be a table, got {value!r}")
        if allowed is not None and set(value) - allowed:
            raise ConfigError(
                f"{where}: [{key}] unknown key(s) {sorted(set(value) - allowed)}; allowed: {sorted(allowed)}"
            )
        return dict(value)

    def vector(key: str, value: Any, count: int, positive: bool = False) -> tuple[float, ...]:
        ok = (
            isinstance(value, list)
            and len(value) == count
            and all(
                not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v) for v in value
            )
            and (not positive or all(v > 0 for v in value))
        )
        if not ok:
            what = "positive numbers" if positive else "numbers"
            raise ConfigError(f"{where}: {key} must be a list of {count} {what}, got {value!r}")
        return tuple(float(v) for v in value)

    def payload(i: int, item: dict[str, Any]) -> Payload:
        key = f"payloads[{i}]"
        unknown = set(item) - _PAYLOAD_KEYS
        missing = {"name", "parent", "mass", "com", "inertia"} - set(item)
        if unknown or missing:
            raise ConfigError(
                f"{where}: {key}: unknown {sorted(unknown)} / missing {sorted(missing)} key(s); "
                f"allowed: {sorted(_PAYLOAD_KEYS)}"
            )
        mass = item["mass"]
        if (
            isinstance(mass, bool)
            or not isinstance(mass, int | float)
            or not (math.isfinite(mass) and mass > 0)
        ):
            raise ConfigError(f"{where}: {key}.mass must be a number > 0 [kg], got {mass!r}")
        return Payload(
            name=text(f"{key}.name", item["name"]),
            parent=text(f"{key}.parent", item["parent"]),
            mass=float(mass),
            com=vector(f"{key}.com", item["com"], 3),  # type: ignore[arg-type]
            inertia=vector(f"{key}.inertia", item["inertia"], 3, positive=True),  # type: ignore[arg-type]
            box=vector(f"{key}.box", item["box"], 3, positive=True) if "box" in item else (),
        )

    joints = table("joints", set(SIDES))
    if set(joints) != set(SIDES):
        raise ConfigError(f"{where}: [joints] must list both legs: {', '.join(SIDES)}")
    legs = tuple(names(f"joints.{side}", joints[side]) for side in SIDES)
    if len(legs[0]) != len(legs[1]):
        raise ConfigError(f"{where}: the legs have {len(legs[0])} and {len(legs[1])} joints (must match)")
    all_joints = (*legs[0], *legs[1])
    if len(set(all_joints)) != len(all_joints):
        raise ConfigError(f"{where}: a joint is listed twice in [joints]")
    wheels = table("wheels", {"links", "profile", "contact"})
    if "links" not in wheels:
        raise ConfigError(f"{where}: missing key 'wheels.links'")
    profile = wheels.get("profile", "flat")
    if profile not in TYRE_PROFILES:
        raise ConfigError(f"{where}: wheels.profile must be one of {list(TYRE_PROFILES)}, got {profile!r}")
    contact = wheels.get("contact", "rims")
    if contact not in TYRE_CONTACTS:
        raise ConfigError(f"{where}: wheels.contact must be one of {list(TYRE_CONTACTS)}, got {contact!r}")
    if contact == "patch" and profile != "flat":
        raise ConfigError(
            f"{where}: wheels.contact = 'patch' is a flat tyre's (wheels.profile is {profile!r})"
        )
    nominal = table("nominal")
    for joint, angle in nominal.items():
        if joint not in all_joints:
            raise ConfigError(f"{where}: nominal.{joint}: not a joint of [joints]")
        if isinstance(angle, bool) or not isinstance(angle, int | float) or not math.isfinite(angle):
            raise ConfigError(f"{where}: nominal.{joint} must be an angle [rad], got {angle!r}")
    modes = names("modes", data.get("modes", ["roll"]))
    bad = set(modes) - set(MODES)
    if bad or "roll" not in modes:
        raise ConfigError(f"{where}: modes must include 'roll' and be among {list(MODES)}, got {list(modes)}")
    payloads = tuple(payload(i, item) for i, item in enumerate(_list_of_tables(where, data)))
    return RobotSpec(
        name=text("name", data["name"]),
        urdf=text("urdf", data["urdf"]),
        base_link=text("base_link", data["base_link"]),
        leg_joints=legs,  # type: ignore[arg-type]
        wheel_links=names("wheels.links", wheels["links"], 2),  # type: ignore[arg-type]
        wheel_radius=length("wheel_radius"),
        wheel_width=length("wheel_width"),
        nominal={k: float(v) for k, v in nominal.items()},
        modes=modes,
        summary=str(data.get("summary", "")),
        planner=table("planner"),
        wbc=table("wbc"),
        fall=table("fall"),
        payloads=payloads,
        tyre_profile=profile,
        tyre_contact=contact,
        source=source,
    )
