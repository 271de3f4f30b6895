"""The `mjdrive` CLI: exit codes and one-line messages for bad input, nothing half-written."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest

from mjdrive.scenarios.cli import EXIT_BAD_INPUT, main


def _error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    # announcements ("mjdrive: the plant runs the python path ...") may come first, one line each
    start = err.find("mjdrive: error: ")
    assert start >= 0 and "Traceback" not in err, err
    assert all(line.startswith("mjdrive: ") for line in err[:start].splitlines()), err
    return err


def test_list_names_scenarios_and_roads(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "banked-curve" in out and "public-road" in out and "flat-straight" in out


def test_unknown_scenario(capsys, tmp_path: Path) -> None:
    err = _error(capsys, ["run", "banked-curv", "--out", str(tmp_path / "x")])
    assert "did you mean 'banked-curve'" in err
    assert not (tmp_path / "x").exists()


def test_malformed_toml_and_wrong_type(capsys, tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("duration_s = = 3\n")
    assert "malformed TOML" in _error(capsys, ["run", str(bad)])
    wrong = tmp_path / "wrong.toml"
    wrong.write_text('duration_s = "long"\n')
    assert "'duration_s' must be a number" in _error(capsys, ["run", str(wrong)])


def test_unknown_set_key(capsys, tmp_path: Path) -> None:
    err = _error(
        capsys, ["run", "banked-curve", "--set", "stack.laterl=rhsc", "--out", str(tmp_path / "y")]
    )
    assert "did you mean 'stack.lateral'" in err
    assert not (tmp_path / "y").exists()


def test_bad_road_file_override(capsys, tmp_path: Path) -> None:
    road = tmp_path / "road.toml"
    road.write_text(
        'name = "r"\n[lanes]\ncount = 2\nwidth_m = 3.5\n[[plan_view]]\ntype = "lin"\n'
        "length_m = 10.0\n"
    )
    err = _error(
        capsys, ["run", "banked-curve", "--set", f"road.file={road}", "--out", str(tmp_path / "z")]
    )
    assert "road.toml" in err
    assert not (tmp_path / "z").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write to read-only folders")
def test_unwritable_output_folder(capsys, tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(stat.S_IRUSR | stat.S_IXUSR)
    err = _error(capsys, ["run", "banked-curve", "--duration", "1", "--out", str(locked / "o")])
    assert "not writable" in err


def test_output_path_that_is_a_file(capsys, tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    err = _error(capsys, ["run", "banked-curve", "--duration", "1", "--out", str(blocker)])
    assert "not writable" in err


def test_road_command_writes_json(capsys, tmp_path: Path) -> None:
    target = tmp_path / "road.json"
    assert main(["road", "banked-curve", "--step", "50", "--json", str(target)]) == 0
    data = json.loads(target.read_text())
    from mjdrive.world.road_file import load_road

    assert data["length_m"] == pytest.approx(load_road("banked-curve").length_m)
    assert data["samples"][-1]["s_m"] <= data["length_m"]
    keys = {"s_m", "x_m", "y_m", "z_m", "heading_rad", "curvature_1pm", "grade_rad", "bank_rad"}
    assert keys <= set(data["samples"][0])
    assert min(s["bank_rad"] for s in data["samples"]) == pytest.approx(-0.10472, abs=1e-4)
