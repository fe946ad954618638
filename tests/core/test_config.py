"""Layered configuration: TOML then --set overrides, parsed by declared type, clear errors."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from rollwalk.config import apply_overrides, field_paths, load_toml, set_value, to_dict
from rollwalk.errors import ConfigError


@dataclass
class Inner:
    gain: float = 1.0
    steps: int = 3
    side: Literal["left", "right"] = "left"
    enabled: bool = False
    weights: tuple[float, float] = (1.0, 2.0)


@dataclass
class Outer:
    name: str = "x"
    inner: Inner = field(default_factory=Inner)
    maybe: float | None = None


def test_every_field_is_reachable_by_dotted_key():
    assert set(field_paths(Outer())) == {
        "name",
        "inner.gain",
        "inner.steps",
        "inner.side",
        "inner.enabled",
        "inner.weights",
        "maybe",
    }


def test_overrides_are_parsed_by_type():
    cfg = Outer()
    apply_overrides(
        cfg,
        [
            "inner.gain=2.5",
            "inner.steps=7",
            "inner.side=right",
            "inner.enabled=true",
            "inner.weights=3,4",
            "maybe=0.5",
            "name=y",
        ],
    )
    assert cfg.inner.gain == 2.5 and isinstance(cfg.inner.gain, float)
    assert cfg.inner.steps == 7 and cfg.inner.side == "right" and cfg.inner.enabled is True
    assert cfg.inner.weights == (3.0, 4.0) and cfg.maybe == 0.5 and cfg.name == "y"
    set_value(cfg, "maybe", "none")
    assert cfg.maybe is None


@pytest.mark.parametrize(
    "override, fragment",
    [
        ("inner.gian=1", "no 'gian'"),
        ("inner.gain=abc", "expected a number"),
        ("inner.gain=nan", "finite"),
        ("inner.steps=1.5", "integer"),
        ("inner.side=up", "choose one of left, right"),
        ("inner.enabled=maybe", "true or false"),
        ("inner=3", "is a section"),
        ("novalue", "key=value"),
        ("inner.weights=1,2,3", "expected 2 values"),
    ],
)
def test_bad_overrides_raise_clear_errors(override, fragment):
    with pytest.raises(ConfigError, match=fragment):
        apply_overrides(Outer(), [override])


def test_toml_layer(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('name = "from-file"\n[inner]\ngain = 4.0\nside = "right"\n')
    cfg = Outer()
    load_toml(cfg, path)
    apply_overrides(cfg, ["inner.gain=5"])  # --set wins over the file
    assert cfg.name == "from-file" and cfg.inner.side == "right" and cfg.inner.gain == 5.0
    assert to_dict(cfg)["inner"]["weights"] == [1.0, 2.0]


def test_toml_errors(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_toml(Outer(), tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = = 3")
    with pytest.raises(ConfigError, match="malformed TOML"):
        load_toml(Outer(), bad)
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[inner]\nfoo = 1\n")
    with pytest.raises(ConfigError, match="no 'foo'"):
        load_toml(Outer(), unknown)
