"""``rollwalk reproduce``: the document from made-up rows (no simulation), the claims' commands
and configs, bad input, and one tiny end-to-end run of a 1 s ``stand``."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from rollwalk import reproduce as rp
from rollwalk.config import apply_overrides
from rollwalk.errors import ConfigError
from rollwalk.scenarios import get_scenario

FACTS = {"date": "2026-01-01 00:00 UTC", "machine": "test CPU, 2 cores", "software": "rollwalk test"}


def _row(claim: str, sim: str, success: bool, **metrics) -> rp.Row:
    reasons = [] if success else ["mean lateral speed -0.066 m/s, not within 0.05 of 0 m/s"]
    return rp.Row(
        claim,
        sim,
        metrics={
            "success": success,
            "failure_reasons": reasons,
            "wall_time_s": 12.0,
            "duration_s": 8.0,
            **metrics,
        },
        config={"planner": {"lqr_q": [1.0, 1e4, 1.0, 1e3], "lqr_r": 10.0}},
        strip="docs/images/reproducing/rolling.png" if sim == "mujoco" else None,
    )


def test_document_states_figures_failures_and_errors():
    rows = [
        _row("rolling", "mujoco", True, rise_time_s=0.644, speed_error=0.0027, mean_speed=1.0012),
        _row("rolling", "pybullet", True, rise_time_s=0.651, speed_error=0.0031, mean_speed=0.999),
        _row("hybrid", "mujoco", False, steps=32.0, hybrid_mean_lateral_speed=-0.066),
        rp.Row("hybrid", "pybullet", error="RuntimeError: the QP diverged"),
    ]
    doc = rp.render_document(rows, FACTS, complete=False)
    table = {line.split("|")[1].strip(): line for line in doc.splitlines() if line.startswith("| ")}
    assert "Q (1, 10000, 1, 1000); R 10; 90 % rise 0.64 s; steady error 2.7 mm/s" in table["rolling"]
    assert table["rolling"].rstrip().endswith("| pass | pass |")
    assert "steps 32" in table["hybrid"]  # a count that came back as a float, shown as an int
    assert "lateral -0.066 m/s" in table["hybrid"]
    assert table["hybrid"].rstrip().endswith("| **FAIL** | **ERROR** |")
    assert "RuntimeError: the QP diverged" in table["hybrid"]
    assert "failed: mean lateral speed -0.066 m/s" in doc  # the reasons, not hidden
    assert table["box"].count("not run") == 2 and "Partial reproduction" in doc
    assert "**2 of 4 runs pass**" in doc and "test CPU, 2 cores" in doc and "2026-01-01" in doc
    assert "![rolling snapshots (mujoco, side view)](docs/images/reproducing/rolling.png)" in doc
    assert "steady error 2.7 mm/s" not in rp.render_document([], FACTS)  # nothing run: no figure
    assert "Partial reproduction" not in rp.render_document(rows, FACTS, complete=True)


def test_every_claim_is_a_valid_command_of_a_known_scenario():
    assert len(set(rp.claim_names())) == len(rp.CLAIMS)
    for claim in rp.CLAIMS:
        scenario = get_scenario(claim.scenario)
        config = scenario.defaults()
        apply_overrides(config, [*claim.overrides, "video.snapshots=true", f"video.view={claim.view}"])
        apply_overrides(config, [f"video.snapshot_span={claim.span}"])
        scenario.prepare(config)  # validated: a typo in a claim's --set fails here
        assert claim.command("pybullet").startswith(f"rollwalk run {claim.scenario} --sim pybullet")
    rolling = next(c for c in rp.CLAIMS if c.name == "rolling-step")
    assert rolling.command("mujoco").endswith("--set command.ramp_acceleration=0")
    assert {c.view for c in rp.CLAIMS if c.name in ("walking", "hybrid")} == {"front"}  # lateral motions
    assert next(c for c in rp.CLAIMS if c.name == "barrier").view == "rear"  # the wall stays beyond


def test_unknown_claim_is_bad_input():
    with pytest.raises(ConfigError, match="unknown claim nosuch; choose from rolling"):
        rp.select_claims(["rolling", "nosuch"])
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    out = subprocess.run(
        [sys.executable, "-m", "rollwalk.cli", "reproduce", "--only", "nosuch"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert out.returncode == 2 and "unknown claim nosuch" in out.stderr and "Traceback" not in out.stderr


def test_end_to_end_on_a_short_stand(tmp_path):
    """The real runner on a 1 s stand: metrics read back, the strip copied next to the document."""
    claim = rp.Claim(
        "stand",
        "test",
        "stands",
        "stand",
        overrides=("duration_s=1.0",),
        figures=(rp.Figure("com_drift", "CoM drift", "{:.1f} mm", 1000.0),),
        view="front",
    )
    doc = tmp_path / "doc" / "REPRODUCING.md"
    rows = rp.reproduce(tmp_path / "runs", doc, [claim], ["mujoco"])
    (row,) = rows
    assert row.error is None and row.passed, row
    assert row.config["video"]["view"] == "front"
    assert row.metrics["duration_s"] == pytest.approx(1.0, abs=0.01)
    text = doc.read_text()
    assert "`rollwalk run stand --sim mujoco --set duration_s=1.0`: pass — CoM drift" in text
    if row.strip is None:
        pytest.skip("no OpenGL context for MuJoCo offscreen rendering: no strip")
    assert (doc.parent / row.strip).is_file() and row.strip in text
