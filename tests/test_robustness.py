"""``rollwalk robustness`` (rollwalk.robustness): the threshold rule, the run list of a study,
the markdown and the doc section it replaces, bad input. No simulation: the runs themselves are
``rollwalk sweep``'s executor (tests/test_sweep.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rollwalk import robustness as rb
from rollwalk.cli import main
from rollwalk.errors import ConfigError


def _row(value: float, fell: bool, sim: str = "mujoco", case: str = "+y", **extra: object) -> dict:
    return {"value": value, "fell": fell, "sim": sim, "case": case, "success": not fell, "seed": 0, **extra}


def test_threshold_is_the_largest_value_survived_with_all_smaller_ones() -> None:
    rows = [_row(0.3, False), _row(0.4, False), _row(0.5, True), _row(0.6, False)]
    assert rb.threshold(rows) == (0.4, 0.5)  # 0.6 survived by chance: not counted
    assert rb.threshold([_row(0.3, True)]) == (0.0, 0.3)
    assert rb.threshold([_row(0.3, False), _row(0.4, False)]) == (0.4, None)
    # one seed of a value fell: the value fell; an error is no survival
    rows = [_row(0.3, False), _row(0.4, False), _row(0.4, True), _row(0.5, False, error="x")]
    assert rb.threshold(rows) == (0.3, 0.4)


def test_a_push_study_runs_every_direction_value_sim_and_seed() -> None:
    study = next(s for s in rb.STUDIES if s.name == "push_stand")
    specs = rb._specs(study, (0.3, 0.5), ("mujoco", "pybullet"), (0, 1))
    assert len(specs) == 4 * 2 * 2 * 2
    pushes = {(s.values["_case"], s.values["_value"]): s.values["push.delta_v"] for s in specs}
    assert pushes[("+x", 0.3)] == "0.3,0,0" and pushes[("-y", 0.5)] == "0,-0.5,0"
    scenario, config = rb._base_config(study)
    assert scenario.name == "stand" and config.push.time_s == 1.0 and config.duration_s == 3.5


def test_markdown_tables_and_the_doc_section(tmp_path: Path) -> None:
    study = next(s for s in rb.STUDIES if s.name == "push_stand")
    grid = next(s for s in rb.STUDIES if s.name == "mass")
    results = [
        rb.StudyResult(study, [_row(0.3, False), _row(0.4, True), _row(0.3, False, sim="pybullet")]),
        rb.StudyResult(
            grid, [_row(0.8, False, case="", speed_error=0.01), _row(0.8, True, case="", speed_error=0.03)]
        ),
    ]
    text = rb.markdown(results, ("mujoco", "pybullet"), True, "rollwalk robustness --quick")
    assert "| +y | 0.3 / 0.4 [0.3, 0.4] | 0.3 / — [0.3] |" in text
    assert "| 0.8 | 1/2, 0.020 (1 fell) |" in text
    doc = tmp_path / "doc.md"
    doc.write_text(f"intro\n{rb.BEGIN}\nstale table\n{rb.END}\nrest\n")
    rb.replace_section(doc, text)
    content = doc.read_text()
    assert content.startswith("intro\n") and content.endswith("rest\n") and "stale table" not in content
    assert text in content
    with pytest.raises(ConfigError, match="no"):
        rb.replace_section(tmp_path / "missing.md", text)
    (tmp_path / "plain.md").write_text("no markers")
    with pytest.raises(ConfigError, match="section"):
        rb.replace_section(tmp_path / "plain.md", text)
    assert rb.heat_map(results[0], ("mujoco", "pybullet"), tmp_path).exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["robustness", "--studies", "nope"],
        ["robustness", "--sims", "gazebo"],
        ["robustness", "--workers", "0"],
        ["robustness", "--set", "planner.nope=1", "--studies", "mass", "--quick"],
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) <= 2 and err[-1].startswith("rollwalk: error:")


def test_from_results_renders_without_running(tmp_path: Path) -> None:
    """``--from results.jsonl`` writes the tables of a previous run (and the doc's section, its
    heat maps beside the doc) without a simulation."""
    import json

    rows = [
        {**_row(0.3, False), "study": "push_stand"},
        {**_row(0.4, True), "study": "push_stand"},
        {"study": "other", "value": 1.0},
    ]
    results = tmp_path / "results.jsonl"
    results.write_text("".join(json.dumps(r) + "\n" for r in rows))
    doc = tmp_path / "robustness.md"
    doc.write_text(f"{rb.BEGIN}\n{rb.END}\n")
    argv = ["robustness", "--from", str(results), "--studies", "push_stand", "--quick", "--sims", "mujoco"]
    assert main([*argv, "--out", str(tmp_path / "out"), "--doc", str(doc)]) == 0
    content = doc.read_text()
    assert "| +y | 0.3 / 0.4 [0.3, 0.4] |" in content
    assert "(robustness-envelope/push_stand.png)" in content
    assert (tmp_path / "robustness-envelope" / "push_stand.png").exists()
    (tmp_path / "bad.jsonl").write_text("not json\n")
    assert main(["robustness", "--from", str(tmp_path / "bad.jsonl"), "--out", str(tmp_path / "o2")]) == 2
