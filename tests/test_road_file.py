"""TOML road files: the built-in set and strict validation of bad input."""

import json

import pytest

from mjdrive.world.road_file import RoadFileError, builtin_road_names, load_road
from mjdrive.world.sampling import sample_road

GOOD = """
name = "t"
[lanes]
count = 2
width_m = 3.5
[[plan_view]]
type = "line"
length_m = 100.0
[[plan_view]]
type = "arc"
length_m = 50.0
curvature_1pm = 0.002
[bank_stations]
s_m = [0.0, 100.0, 150.0]
bank_deg = [0.0, 0.0, -2.0]
"""


def _write(tmp_path, text):
    p = tmp_path / "road.toml"
    p.write_text(text)
    return p


def test_builtin_roads_load():
    names = builtin_road_names()
    assert {"banked-curve", "flat-straight", "public-road", "lk-curve"} <= set(names)
    pub = load_road("public-road")
    assert 10_500 < pub.length_m < 12_000  # ~400 s at ~100 km/h
    assert load_road("flat-straight").length_m == 2000.0


def test_good_file_and_sampling_contract(tmp_path):
    r = load_road(_write(tmp_path, GOOD))
    assert r.length_m == 150.0 and r.right_edge_t_m == -3.5
    d = sample_road(r, 40.0).to_json_dict()
    json.dumps(d)
    assert d["length_m"] == 150.0
    assert [x["s_m"] for x in d["samples"]] == [0.0, 40.0, 80.0, 120.0, 150.0]
    assert set(d["samples"][0]) == {
        "s_m",
        "x_m",
        "y_m",
        "z_m",
        "heading_rad",
        "curvature_1pm",
        "grade_rad",
        "bank_rad",
    }
    assert d["samples"][-1]["bank_rad"] == pytest.approx(-0.0349066, rel=1e-5)
    assert "length 150.000 m" in sample_road(r, 40.0).format_table()


@pytest.mark.parametrize(
    ("old", "new", "pattern"),
    [
        (
            "length_m = 100.0",
            "length_m = -100.0",
            r"road.toml: \[\[plan_view\]\] #1.length_m: "
            "expected a positive number",
        ),
        ('type = "arc"', 'type = "circle"', r"#2.type: expected one of line, arc, spiral"),
        (
            "curvature_1pm = 0.002",
            "curvatur_1pm = 0.002",
            r"unknown key 'curvatur_1pm'; did you "
            "mean 'curvature_1pm'",
        ),
        ("width_m = 3.5", "", r"\[lanes\]: missing required key 'width_m'"),
        ("curvature_1pm = 0.002", "curvature_1pm = nan", r"curvature_1pm: expected a finite"),
        (
            "s_m = [0.0, 100.0, 150.0]",
            "s_m = [0.0, 150.0, 100.0]",
            r"\[bank_stations\].s_m: expected strictly increasing stations",
        ),
        ("bank_deg = [0.0, 0.0, -2.0]", "bank_deg = [0.0, -2.0]", r"bank_deg: expected 3 values"),
    ],
)
def test_bad_input_names_file_field_and_form(tmp_path, old, new, pattern):
    assert old in GOOD
    with pytest.raises(RoadFileError, match=pattern):
        load_road(_write(tmp_path, GOOD.replace(old, new)))


def test_unknown_road_and_bad_toml(tmp_path):
    with pytest.raises(RoadFileError, match="not a built-in road name"):
        load_road("no-such-road")
    with pytest.raises(RoadFileError, match="not valid TOML"):
        load_road(_write(tmp_path, "name = "))
    bad = GOOD + "\n[[elevation]]\ns_m = 0.0\na = 1.0\n[[elevation]]\ns_m = 0.0\na = 2.0\n"
    with pytest.raises(RoadFileError, match=r"\[\[elevation\]\] #2.s_m: expected a station"):
        load_road(_write(tmp_path, bad))
