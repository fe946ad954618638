"""Loading the robots of the specs in tests: a robot whose description package is not installed
is skipped (``pip install 'rollwalk[robots]'``; the ``dev`` extra has them, so CI runs them); any
other failure to load it fails the test."""

from __future__ import annotations

import importlib.util

import pytest

from rollwalk.robot.catalog import robot_model
from rollwalk.robot.model import RobotModel
from rollwalk.robot.spec import load_spec


def load_or_skip(name: str) -> RobotModel:
    """The robot ``name``; skips only when its ``package:MODULE`` URDF's module is missing."""
    urdf = load_spec(name).urdf
    if urdf.startswith("package:") and importlib.util.find_spec(urdf.split(":", 1)[1]) is None:
        pytest.skip(f"robot {name!r} needs {urdf.split(':', 1)[1]}: pip install 'rollwalk[robots]'")
    return robot_model(name)
