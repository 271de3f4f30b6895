"""Issue 13, points 8-12: every listed traceback and silently accepted input is a clear error
(`mjdrive: error: ...` naming the file or key, exit 2, nothing written); help texts."""

from __future__ import annotations

from pathlib import Path

import pytest

from mjdrive.scenarios.cli import EXIT_BAD_INPUT, main

XODR = """<?xml version="1.0"?>
<OpenDRIVE><header revMajor="1" revMinor="6"/>
<road name="r" length="{length}" id="1" junction="-1"><planView>{geometries}</planView>
<lanes><laneSection s="0"><center><lane id="0" type="none"/></center>
<right><lane id="{lane}" type="driving"><width sOffset="0" a="{width}" b="0" c="0" d="0"/>
</lane></right></laneSection></lanes></road></OpenDRIVE>
"""
LINE = '<geometry s="{s}" x="{x}" y="0" hdg="0" length="{n}"><line/></geometry>'


def _xodr(tmp_path: Path, *, length=400, lane="-1", width="3.5", geometries=None) -> Path:
    geometries = geometries or (LINE.format(s=0, x=0, n=200) + LINE.format(s=200, x=200, n=200))
    path = tmp_path / "road.xodr"
    path.write_text(XODR.format(length=length, lane=lane, width=width, geometries=geometries))
    return path


def _error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith("mjdrive: error: ") and "Traceback" not in err
    return err


def _run_error(capsys, tmp_path: Path, *args: str) -> str:
    out = tmp_path / "out"
    err = _error(capsys, ["run", "lk-offset", "--duration", "1", "--out", str(out), *args])
    assert not out.exists(), "a refused run must write nothing"
    return err


@pytest.mark.parametrize(
    ("setting", "named"),
    [
        ("physics_step_s=0.02", "'physics_step_s' must be from 0.0001 to 0.005 s"),
        ("physics_step_s=1e-7", "'physics_step_s' must be from 0.0001"),  # point 11: no hang
        ("sensors.noise_scale=-1", "'sensors.noise_scale' must be >= 0"),
        ("sensors.overrides.foo=1", "'sensors.overrides': SensorConfig override: unknown key"),
        ("recording.decimate_3d=0", "'recording.decimate_3d' must be >= 1"),
        ("road.surface_height_error_m=-1", "'road.surface_height_error_m' must be > 0"),
        ('driver.speed_profile=[[0,"a"]]', "'driver.speed_profile' entry 1 must be"),
        ("initial.speed_kph=1e6", "'initial.speed_kph' must be from 0 to 250 km/h"),
        ("initial.speed_kph=-5", "'initial.speed_kph' must be from 0 to 250 km/h"),
        ("sensors.camera_noise_scale=-1", "'sensors.camera_noise_scale' must be >= 0"),
        ("kind=foo", "'kind' = 'foo' is not one of drive, model-check"),
    ],
)
def test_bad_scenario_values(capsys, tmp_path: Path, setting: str, named: str) -> None:
    assert named in _run_error(capsys, tmp_path, "--set", setting)


def test_bad_seed_and_duration(capsys, tmp_path: Path) -> None:
    assert "--seed: expected a non-negative integer, got -1" in _run_error(
        capsys, tmp_path, "--seed", "-1"
    )
    err = _run_error(capsys, tmp_path, "--duration", "nan")
    assert "--duration: expected a positive number of seconds, got nan" in err


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [
        ({"width": "0"}, "<lane id='-1'><width a>: expected a lane width from 2 to 10 m, got 0"),
        ({"width": "-3.5"}, "<width a>: expected a lane width from 2 to 10 m, got -3.5"),
        ({"lane": "minus1"}, "<lane id='minus1'>: expected an integer id"),
        ({"length": 450}, "<road length='450'>: expected the sum of the <geometry> lengths"),
        (
            {"geometries": LINE.format(s=0, x=0, n=200) + LINE.format(s=200, x=215, n=200)},
            "<geometry s='200'>: starts 15 m and 0 rad away from the end of the previous",
        ),
        (
            {"geometries": LINE.format(s=0, x=0, n=200) + LINE.format(s=150, x=200, n=200)},
            "<geometry s='150'>: expected s = 200",
        ),
        (
            {
                "geometries": '<geometry s="0" x="0" y="0" hdg="0" length="400">'
                '<arc curvature="10"/></geometry>'
            },
            "<arc> curvature: expected a curvature of at most 0.2 1/m",
        ),
    ],
)
def test_bad_opendrive_roads(capsys, tmp_path: Path, kwargs: dict, named: str) -> None:
    road = _xodr(tmp_path, **kwargs)
    assert named in _error(capsys, ["road", str(road)])
    assert named in _run_error(capsys, tmp_path, "--set", f"road.file={road}")


def test_a_consistent_opendrive_road_loads(capsys, tmp_path: Path) -> None:
    assert main(["road", str(_xodr(tmp_path)), "--step", "100"]) == 0
    assert "length 400.000 m, 5 samples" in capsys.readouterr().out


def test_undrivable_toml_road_is_refused_quickly(capsys, tmp_path: Path) -> None:
    """Point 8: curvature 1e5 1/m made `mjdrive road` hang; a 1 m lane is too narrow."""
    road = tmp_path / "tight.toml"
    body = 'type = "arc"\nlength_m = 100.0\ncurvature_1pm = 1e5\n'
    road.write_text(f'name = "t"\n[lanes]\ncount = 1\nwidth_m = 3.5\n[[plan_view]]\n{body}')
    assert "[[plan_view]] #1.curvature_1pm: expected a curvature of at most 0.2" in _error(
        capsys, ["road", str(road)]
    )
    road.write_text(
        'name = "t"\n[lanes]\ncount = 1\nwidth_m = 1.0\n[[plan_view]]\ntype = "line"\n'
        "length_m = 100.0\n"
    )
    assert "[lanes].width_m: expected a lane width from 2 to 10 m" in _error(
        capsys, ["road", str(road)]
    )


def test_road_sampling_limits(capsys, tmp_path: Path) -> None:
    """Points 8 and 9: `--step 1e-6` grew to 24 GB; `--step 0` and a missing --json folder
    gave tracebacks."""
    assert "more than the limit of 1,000,000" in _error(
        capsys, ["road", "banked-curve", "--step", "1e-6"]
    )
    assert "--step: expected a positive number of metres, got 0" in _error(
        capsys, ["road", "banked-curve", "--step", "0"]
    )
    missing = tmp_path / "no" / "such" / "x.json"
    assert "the folder" in _error(capsys, ["road", "banked-curve", "--json", str(missing)])


def test_reproduce_checks_its_output_first(capsys, tmp_path: Path) -> None:
    """Point 11: the output path is checked before any case runs."""
    err = _error(capsys, ["reproduce", "--quick", "--output", str(tmp_path / "no" / "r.md")])
    assert "--output" in err and "does not exist" in err


def _traffic_run(capsys, tmp_path: Path, trace: Path | str) -> str:
    return _run_error_named(capsys, tmp_path, "acc-1", "--set", f"traffic.lead_trace={trace}")


def _run_error_named(capsys, tmp_path: Path, scenario: str, *args: str) -> str:
    out = tmp_path / "out"
    err = _error(capsys, ["run", scenario, "--duration", "1", "--out", str(out), *args])
    assert not out.exists()
    return err


@pytest.mark.slow
def test_lead_trace_errors(capsys, tmp_path: Path, monkeypatch) -> None:
    """Points 10 and 11: a trace at 1e6 m/s; a missing trace is reported as typed."""
    fast = tmp_path / "fast.csv"
    fast.write_text("time,speed\n0,10\n1,1e6\n2,10\n")
    assert "must be finite and >= 0, at most 100 m/s" in _traffic_run(capsys, tmp_path, fast)
    monkeypatch.chdir(tmp_path)
    err = _traffic_run(capsys, tmp_path, "nosuch.csv")
    assert "'traffic.lead_trace': nosuch.csv: speed-trace file not found" in err


def test_csv_with_a_bom_is_read(tmp_path: Path) -> None:
    """Point 11: a UTF-8 byte-order mark is not part of the first column's name."""
    from mjdrive.world.traffic import load_speed_trace

    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbftime,speed\n0,10\n1,11\n2,12\n")
    trace = load_speed_trace(path, smoothing_s=0.0)
    assert list(trace.time_s) == [0.0, 1.0, 2.0]


@pytest.mark.parametrize(
    ("command", "texts"),
    [
        (["run", "--help"], ("--seed N", "random seed", "--duration S", "simulated seconds")),
        (["road", "--help"], ("--step M", "station step", "--json PATH")),
        (["reproduce", "--help"], ("--output PATH", "Markdown file", "--quick", "shortened")),
        (["bench", "--help"], ("road, plant, robustness", "acc")),
    ],
)
def test_help_texts(capsys, command: list[str], texts: tuple[str, ...]) -> None:
    with pytest.raises(SystemExit) as done:
        main(command)
    assert done.value.code == 0
    out = capsys.readouterr().out
    for text in texts:
        assert text in out, text
