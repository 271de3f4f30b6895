"""`mjdrive reproduce --case NAME` rewrites one section of the results file and keeps the rest."""

from __future__ import annotations

from pathlib import Path

import pytest

from mjdrive.scenarios.studies import reproduce


def _case(label: str):
    def rows(quick: bool) -> list[reproduce.ResultRow]:
        return [reproduce.ResultRow(label, "q", "-", f"{label} ours quick={quick}", "t", True)]

    return rows


def test_one_case_rewrites_its_section_only(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(reproduce, "CASES", {"a": _case("A1"), "b": _case("B1")})
    out = tmp_path / "results.md"
    reproduce.run_reproduction(output=out)
    first = out.read_text()
    assert "A1 ours" in first and "B1 ours" in first
    monkeypatch.setattr(reproduce, "CASES", {"a": _case("A2"), "b": _case("B2")})
    reproduce.run_reproduction(output=out, quick=True, cases=["b"])
    text = out.read_text()
    assert "A1 ours quick=False" in text  # kept, with its own stamp
    assert "B2 ours quick=True" in text and "B1" not in text
    assert text.index("## case `a`") < text.index("## case `b`")
    assert "`mjdrive reproduce --case b --quick`" in text


def test_an_unknown_case_is_refused_before_anything_runs(tmp_path: Path) -> None:
    with pytest.raises(reproduce.ScenarioError, match="unknown case"):
        reproduce.run_reproduction(output=tmp_path / "r.md", cases=["nope"])
    assert not (tmp_path / "r.md").exists()


def test_a_pipe_inside_a_cell_is_escaped() -> None:
    row = reproduce.ResultRow("c", "max |offset|", "-", "0.1 m", "|offset| <= 1 m", True)
    line = reproduce.format_results([row]).splitlines()[-1]
    assert line == "| c | max \\|offset\\| | - | 0.1 m | \\|offset\\| <= 1 m | yes |"
