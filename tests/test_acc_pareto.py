"""acc-pareto (issue 19): front extraction and interpolation on hand-made tables, the saving's
sign and window distribution, the sweep engine's `sets` axes and `quick` subsets, and a tiny
campaign (2 windows x 2 settings) on the embedded Dask cluster."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pyarrow as pa
import pytest

from mjdrive.scenarios.config import ScenarioError
from mjdrive.scenarios.studies.acc_pareto import (
    FAMILIES,
    REFERENCE,
    analyse,
    bracket,
    front_fuel_at,
    merge_tables,
    pareto_front,
    saving_pct,
)
from mjdrive.scenarios.sweep.spec import BUILTIN_DIR, expand, load_spec, parse_spec

DEFAULT = FAMILIES[REFERENCE].default


def test_front_drops_dominated_points_and_orders_by_gap_error():
    gap = np.array([0.5, 0.6, 0.55, 0.7, 0.4, 0.5, 0.6])
    fuel = np.array([10.0, 9.0, 9.5, 9.2, 12.0, 10.5, 9.0])
    front = pareto_front(gap, fuel)
    # (0.7, 9.2) and (0.5, 10.5) are dominated; the second (0.6, 9.0) duplicates the first
    assert front.tolist() == [4, 0, 2, 1]
    assert np.all(np.diff(fuel[front]) < 0) and np.all(np.diff(gap[front]) > 0)


def test_front_interpolation_at_equal_gap_error():
    gap, fuel = np.array([0.4, 0.5, 0.6]), np.array([12.0, 10.0, 9.0])
    assert front_fuel_at(gap, fuel, 0.45) == pytest.approx(11.0)
    assert front_fuel_at(gap, fuel, 0.6) == pytest.approx(9.0)
    assert front_fuel_at(gap, fuel, 0.4) == pytest.approx(12.0)
    assert math.isnan(front_fuel_at(gap, fuel, 0.39)) and math.isnan(front_fuel_at(gap, fuel, 0.7))
    assert bracket(gap, 0.55) == (1, 2, pytest.approx(0.5))


def test_saving_sign():
    assert saving_pct(10.0, 9.0) == pytest.approx(10.0)
    assert saving_pct(10.0, 11.0) == pytest.approx(-10.0)


def _table(points: dict[str, list[tuple[float, float]]], *, failed=(), onsets=None) -> pa.Table:
    """A runs table: label -> per window (gap error, fuel); windows 100, 200, ... s."""
    rows = []
    for label, per_window in points.items():
        for k, (gap, fuel) in enumerate(per_window):
            window = 100.0 * (k + 1)
            rows.append({
                "status": "failed" if (label, window) in failed else "completed",
                "controller": label, "traffic.start_s": window, "gap_err_rms_m": gap,
                "fuel_g": fuel, "min_time_gap_s": 1.5 if label.startswith("lq") else 1.4,
                "peak_jerk_mps3": 2.0 if label.startswith("lq") else 1.8,
                "brake_onsets_s": json.dumps((onsets or {}).get(label, [])),
            })  # fmt: skip
    return pa.Table.from_pylist(rows)


def test_comparison_at_the_lq_default_gap_error():
    table = _table(
        {
            DEFAULT: [(0.5, 10.0), (0.5, 10.0), (0.5, 10.0)],
            "lq:low": [(0.3, 11.0), (0.3, 11.0), (0.3, 11.0)],
            "lq:high": [(0.8, 9.5), (0.8, 9.5), (0.8, 9.5)],
            "lq:dominated": [(0.9, 12.0), (0.9, 12.0), (0.9, 12.0)],
            "nmpc:a": [(0.45, 9.7), (0.45, 9.9), (0.45, 10.3)],
            "nmpc:b": [(0.6, 9.5), (0.6, 9.6), (0.6, 10.1)],
            "nmpc:dominated": [(0.7, 10.0), (0.7, 10.0), (0.7, 10.0)],
        },
        failed={("lq:low", 300.0)},  # window 300 s is left out for every setting
        onsets={DEFAULT: [10.0, 20.0], "nmpc:a": [7.5, 19.0], "nmpc:b": [8.0, 18.0]},
    )
    study = analyse(table)
    assert study.campaign.windows == ("100", "200")
    assert study.campaign.dropped_windows == ("300",)
    assert [p.label for p in study.fronts["lq"].vertices] == ["lq:low", DEFAULT, "lq:high"]
    assert [p.label for p in study.fronts["nmpc"].vertices] == ["nmpc:a", "nmpc:b"]
    assert study.gap_m == pytest.approx(0.5)
    c = study.comparisons["nmpc"]
    # NMPC front at 0.5 m: 2/3 of a and 1/3 of b in every window; LQ: the default (10, 10)
    nmpc = (np.array([9.7, 9.9]) * 2.0 + np.array([9.5, 9.6])) / 3.0
    assert c.saving_pct == pytest.approx(100.0 * (20.0 - nmpc.sum()) / 20.0)
    assert c.window_saving_pct.tolist() == pytest.approx((100.0 * (10.0 - nmpc) / 10.0).tolist())
    assert c.worst_window_pct == pytest.approx(2.0) and c.share_worse == 0.0
    assert not c.clipped and c.windows == ("100", "200")
    # the vertices nearest 0.5 m: the LQ default and NMPC a; matched leads 2.5 and 1.0 s
    assert c.nearest == (DEFAULT, "nmpc:a")
    assert c.braking_lead_s == pytest.approx(1.75)
    assert c.min_time_gap_s == (1.5, 1.4) and c.peak_jerk_mps3 == (2.0, 1.8)


def test_a_family_that_burns_more_is_worse_in_every_window():
    table = _table(
        {
            DEFAULT: [(0.5, 10.0), (0.5, 10.0)],
            "lq:low": [(0.3, 11.0), (0.3, 11.0)],
            "nmpc:a": [(0.4, 11.0), (0.4, 12.0)],
            "nmpc:b": [(0.7, 10.5), (0.7, 10.2)],
        }
    )
    c = analyse(table).comparisons["nmpc"]
    assert c.saving_pct < 0.0 and c.share_worse == 1.0 and c.worst_window_pct < c.saving_pct


def test_fronts_that_do_not_overlap_give_no_saving():
    table = _table({DEFAULT: [(0.5, 10.0)], "nmpc:a": [(0.9, 9.0)]})
    c = analyse(table).comparisons["nmpc"]
    assert math.isnan(c.saving_pct) and c.clipped


def _sets_spec(**axis) -> dict:
    return {
        "sweep": {"name": "t", "base": "acc-traffic-platoon", "set": ["duration_s=2"]},
        "axes": {
            "traffic.start_s": {"grid": [211.0, 691.0, 1201.0], "quick": [691.0]},
            "controller": {
                "sets": [['stack.longitudinal="acc-lq"', "acc.config.lq={weight_gap=0.1}"],
                         ['stack.longitudinal="acc-nmpc"']],
                "labels": ["lq:g0.1", "nmpc:default"],
                **axis,
            },
        },
    }  # fmt: skip


def test_sets_axis_and_quick_subsets():
    spec = parse_spec(_sets_spec(quick=["nmpc:default"]), source="t")
    plans = expand(spec)
    assert len(plans) == 6
    assert plans[0].overrides == [
        "traffic.start_s=211.0",
        'stack.longitudinal="acc-lq"',
        "acc.config.lq={weight_gap=0.1}",
    ]
    assert plans[1].columns == {"traffic.start_s": 211.0, "controller": "nmpc:default"}
    quick = expand(spec.shortened())
    assert [p.columns for p in quick] == [{"traffic.start_s": 691.0, "controller": "nmpc:default"}]
    assert spec.hash != parse_spec(_sets_spec(), source="t").hash


@pytest.mark.parametrize(
    ("axis", "message"),
    [
        ({"labels": []}, "one distinct label per sets value"),
        ({"quick": ["lq:nope"]}, "quick"),
        ({"also": ["seed"]}, "also"),
        ({"sets": [["seed=1"], "seed=2"], "labels": ["a", "b"]}, "lists of `--set` strings"),
    ],
)
def test_bad_sets_axes_name_the_key(axis, message):
    with pytest.raises(ScenarioError, match=message):
        parse_spec(_sets_spec(**axis), source="t")


def test_builtin_acc_pareto_spec_pairs_every_setting_with_every_window():
    spec = load_spec("acc-pareto")
    data = tomllib.loads((BUILTIN_DIR / "acc-pareto.toml").read_text())
    labels = data["axes"]["controller"]["labels"]
    assert DEFAULT in labels and all(label.split(":")[0] in FAMILIES for label in labels)
    for s in (spec, spec.shortened()):
        plans = expand(s)
        windows = {p.columns["traffic.start_s"] for p in plans}
        settings = {p.columns["controller"] for p in plans}
        assert len(plans) == len(windows) * len(settings)
    assert len({p.columns["traffic.start_s"] for p in expand(spec)}) == 65


_LABEL_KEYS = {"g": "weight_gap", "v": "weight_rel_speed", "f": "weight_fuel",
               "T": "corridor_return_s", "i": "weight_gap_inner", "c": "weight_corridor",
               "a": "corridor_above_s"}  # fmt: skip
_PREDICTION = {"nmpc": "car_following", "nmpc-v2v": "broadcast", "econ": "car_following",
               "econ-v2v": "broadcast", "econ-w": "car_following", "econ-v2v-w": "broadcast"}


def _label_says(label: str) -> dict[str, object]:
    """What a controller label of acc-pareto.toml states about its setting."""
    family, tokens = label.split(":")
    said: dict[str, object] = {"prediction": _PREDICTION.get(family)}
    for token in tokens.split(","):
        if token == "b0":
            said["corridor_below_s"] = 0.0
        elif token == "s2":
            said["sqp_iterations"] = 2
        elif token == "s2a":
            said["sqp_iterations_applied"] = 2
        elif token[0] == "w":  # a symmetric-by-name corridor: w is the part below
            said["corridor_below_s"] = float(token[1:])
        else:
            said[_LABEL_KEYS[token[0]]] = float(token[1:])
    if family.endswith("-w"):
        said["lead_wander_mps"] = 1.0
    return said


def test_every_acc_pareto_label_names_its_own_setting():
    """Labels pair with settings by position: one inserted out of order relabels every setting
    after it (session 12 ran a campaign so before this test)."""
    axis = tomllib.loads((BUILTIN_DIR / "acc-pareto.toml").read_text())["axes"]["controller"]
    assert len(axis["labels"]) == len(axis["sets"])
    for label, settings in zip(axis["labels"], axis["sets"], strict=True):
        values: dict[str, object] = {}
        for item in settings:
            key, _, value = item.partition("=")
            if key == "acc.prediction":
                values["prediction"] = value.strip('"')
            elif key.startswith("acc.config."):
                table = tomllib.loads(f"t = {value}")["t"]
                values.update(table)
        for key, expected in _label_says(label).items():
            if key == "prediction" and expected is None:
                assert "prediction" not in values, label
                continue
            assert values.get(key) == expected, f"{label}: {key} = {values.get(key)}"


@pytest.mark.slow
def test_tiny_campaign_on_the_embedded_cluster(tmp_path):
    """2 windows x 2 LQ gains, 3 s each: the table carries what the fronts need."""
    from mjdrive.scenarios.studies.acc_pareto_rows import study_rows
    from mjdrive.scenarios.sweep import sweep

    data = tomllib.loads((BUILTIN_DIR / "acc-pareto.toml").read_text())
    data["sweep"]["set"] = ["duration_s=3"]
    data["axes"]["traffic.start_s"] = {"grid": [691.0, 1201.0]}
    axis = data["axes"]["controller"]
    keep = [axis["labels"].index(label) for label in (DEFAULT, "lq:g0.3,v0.1")]
    data["axes"]["controller"] = {"sets": [axis["sets"][i] for i in keep],
                                  "labels": [axis["labels"][i] for i in keep]}  # fmt: skip
    result = sweep(data, out=tmp_path / "c", workers=2)
    table = result.table
    assert table.num_rows == 4 and set(table.column("status").to_pylist()) == {"completed"}
    assert all(isinstance(json.loads(x), list) for x in table.column("brake_onsets_s").to_pylist())
    study = analyse(table)
    assert study.campaign.windows == ("691", "1201")
    fuel = {p.label: p.pooled_fuel_g for p in study.fronts["lq"].points}
    rows = table.to_pylist()
    for label, total in fuel.items():
        assert total == pytest.approx(sum(r["fuel_g"] for r in rows if r["controller"] == label))
    assert study.gap_m == pytest.approx(
        math.sqrt(np.mean([r["gap_err_rms_m"] ** 2 for r in rows if r["controller"] == DEFAULT]))
    )
    out = study_rows("t", table, bound=False, figure=tmp_path / "f.png")
    assert any("front" in r.quantity for r in out) and (tmp_path / "f.png").stat().st_size > 5000


def test_venues_keep_the_controller_axis_and_change_the_windows():
    from mjdrive.scenarios.studies.acc_pareto_venues import VENUES, venue_spec

    platoon = venue_spec(VENUES["platoon"])
    settings = len(platoon.axes[-1].values)
    followers = venue_spec(VENUES["followers"])
    assert [a.key for a in followers.axes] == ["front", "traffic.start_s", "controller"]
    assert len(expand(followers)) == 3 * 9 * settings
    hwfet = venue_spec(VENUES["hwfet"], quick=True)
    assert hwfet.base == "acc-traffic-cycle" and hwfet.derive == "lead-window"
    assert hwfet.axes[-1] == platoon.shortened().axes[-1]
    assert [p.columns["traffic.start_s"] for p in expand(hwfet)][:: len(hwfet.axes[-1].values)] == [
        0.0, 120.0, 240.0, 360.0, 480.0, 600.0, 720.0,
    ]  # fmt: skip


def test_venue_spec_keeps_some_settings_and_every_nth_window():
    from mjdrive.scenarios.studies.acc_pareto_venues import VENUES, venue_spec

    keep = ("lq:g0.05,v0.1", "econ-w:T1,i0.5,c5,w0.02", "econ:T1,i1,c10,w0.02")
    full = venue_spec(VENUES["hwfet"])
    cut = venue_spec(VENUES["hwfet"], controllers=keep, every=2)
    controller = cut.axes[-1]
    assert controller.labels == ("lq:g0.05,v0.1", "econ:T1,i1,c10,w0.02",
                                 "econ-w:T1,i0.5,c5,w0.02")  # the spec's order  # fmt: skip
    by_label = dict(zip(full.axes[-1].labels, full.axes[-1].values, strict=True))
    assert controller.values == tuple(by_label[lab] for lab in controller.labels)
    assert cut.axes[0].values == tuple(30.0 * k for k in range(0, 25, 2))
    followers = venue_spec(VENUES["followers"], controllers=keep[:1], every=2)
    assert len(expand(followers)) == 3 * 5 * 1
    platoon = venue_spec(VENUES["platoon"], controllers=keep[:2], every=13)
    assert [p.columns["traffic.start_s"] for p in expand(platoon)][::2] == [
        31.0, 421.0, 811.0, 1201.0, 1591.0,
    ]  # fmt: skip
    with pytest.raises(ValueError, match="'econ-w:T9'"):
        venue_spec(VENUES["hwfet"], controllers=("econ-w:T9",))
    with pytest.raises(ValueError, match="every must be >= 1"):
        venue_spec(VENUES["hwfet"], every=0)


def test_venue_run_rejects_an_unknown_setting_before_running(capsys):
    from mjdrive.scenarios.studies.acc_pareto_rows import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--run", "hwfet", "--controller", "econ-w:T9", "--no-bound"])
    assert exit_info.value.code == 2
    assert "'econ-w:T9'" in capsys.readouterr().err


def test_venue_run_without_the_reference_needs_a_folder_to_keep_its_runs(capsys):
    from mjdrive.scenarios.studies.acc_pareto_rows import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--run", "hwfet", "--controller", "econ-w:T1,i0.5,c5,a0.05,b0", "--no-bound"])
    assert exit_info.value.code == 2
    assert "give --out DIR" in capsys.readouterr().err


@pytest.mark.slow
def test_derive_rules_for_followers_and_drive_cycles():
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.studies.acc_pareto_venues import follower_vehicles
    from mjdrive.scenarios.sweep.derive import derive
    from mjdrive.scenarios.traffic_spec import resolve_path
    from mjdrive.world.traffic import load_speed_trace

    s = resolve_scenario("acc-traffic-platoon", ["traffic.start_s=691.0", follower_vehicles(4)])
    overrides, _ = derive("platoon-window", s, {})
    path = resolve_path(s["traffic"]["lead_trace"])
    trace = np.genfromtxt(path, delimiter=",", names=True)
    spacing = round(float(np.interp(691.0, trace["Time"], trace["IVS3"])), 3)
    assert f'"gap_m" = {spacing}}}]' in overrides[1]
    car4 = load_speed_trace(path, speed_column="Speed4")
    assert overrides[0] == f"initial.speed_kph={round(car4.speed_at(691.0) * 3.6, 3)}"
    cycle = resolve_scenario("acc-traffic-cycle", ["traffic.start_s=300.0"])
    (speed,), _ = derive("lead-window", cycle, {})
    hwfet = load_speed_trace(resolve_path(cycle["traffic"]["lead_trace"]))
    assert speed == f"initial.speed_kph={round(hwfet.speed_at(300.0) * 3.6, 3)}"
    bad = resolve_scenario("acc-traffic-platoon", [
        'traffic.vehicles=[{id = 1, driver = "trace", column = "Speed1"}, {id = 2}]'
    ])  # fmt: skip
    with pytest.raises(ScenarioError, match="SpeedK with K >= 2"):
        derive("platoon-window", bad, {})


def test_a_family_without_an_entry_is_analysed_under_its_prefix():
    from mjdrive.scenarios.studies.acc_pareto_rows import study_rows

    table = _table({DEFAULT: [(0.5, 10.0)], "lq:low": [(0.3, 11.0)], "new:a": [(0.4, 10.0)]})
    study = analyse(table)
    assert list(study.fronts) == ["lq", "new"] and study.comparisons["new"].saving_pct > 0.0
    rows = study_rows("t", table, bound=False)
    saving = next(r for r in rows if r.quantity.startswith("fuel saving") and "new" in r.quantity)
    assert saving.met is None and saving.target == "reported"


def test_a_later_campaign_replaces_its_families_only():
    """--merge-into: the new campaign's economic settings replace the old campaign's economic
    family; the LQ rows of the old one stay, and a column only one table has is kept."""
    old = _table({DEFAULT: [(0.5, 10.0)] * 2, "lq:high": [(0.8, 9.5)] * 2,
                  "econ:old": [(0.6, 9.0)] * 2, "nmpc:a": [(0.45, 9.7)] * 2})  # fmt: skip
    new = _table({"econ:new": [(0.5, 9.8)] * 2}).append_column("extra", pa.array([1.0, 2.0]))
    merged = merge_tables([old, new])
    labels = merged.column("controller").to_pylist()
    assert sorted(set(labels)) == sorted([DEFAULT, "lq:high", "nmpc:a", "econ:new"])
    assert merged.num_rows == 8 and merged.column("extra").null_count == 6
    assert [p.label for p in analyse(merged).fronts["econ"].points] == ["econ:new"]
    with pytest.raises(ValueError, match="no table"):
        merge_tables([])


def test_settings_with_a_label_suffix_are_split_into_a_family_of_their_own():
    """--split s2: `econ:a,s2` is read on its own front (`econ+s2`), `econ:a` stays."""
    from mjdrive.scenarios.studies.acc_pareto import split_suffix

    table = _table({DEFAULT: [(0.5, 10.0)], "econ:a": [(0.5, 9.8)], "econ:a,s2": [(0.5, 9.6)],
                    "econ:s2x": [(0.6, 9.7)]})  # fmt: skip
    study = analyse(split_suffix(table, "s2"))
    assert [p.label for p in study.fronts["econ+s2"].points] == ["econ+s2:a,s2"]
    assert sorted(p.label for p in study.fronts["econ"].points) == ["econ:a", "econ:s2x"]
    assert study.comparisons["econ+s2"].saving_pct > study.comparisons["econ"].saving_pct
    with pytest.raises(ValueError, match="suffix"):
        split_suffix(table, "a,b")


def test_every_family_is_read_at_a_given_gap_error():
    """--at: the saving at one pooled gap error, the windows worse and the worst one."""
    from mjdrive.scenarios.studies.acc_pareto_rows import savings_at

    table = _table({DEFAULT: [(0.5, 10.0), (0.5, 10.0)], "lq:low": [(0.3, 11.0), (0.3, 11.0)],
                    "econ:a": [(0.4, 9.0), (0.4, 10.2)]})  # fmt: skip
    text = savings_at(table, 0.4)
    row = next(line for line in text.splitlines() if line.startswith("| econ |"))
    # LQ at 0.4 m: 10.5 g per window; econ: 9.0 and 10.2 g: +14.29 % and +2.86 %, pooled +8.57 %
    assert "+8.57 %" in row and "| 0 (0) |" in row and "0.400" in row and "(200)" in row


def test_a_venue_run_honours_the_figure_path_and_the_split(monkeypatch, tmp_path):
    """`--run` with `--figure` and `--split`: both reach the analysis (they were ignored, so a
    held-out venue's run overwrote docs/figures/acc-pareto-VENUE.png and read `,b0` apart only
    when analysed again)."""
    from types import SimpleNamespace

    import pyarrow as pa

    import mjdrive.scenarios.studies.acc_pareto_rows as rows_module
    import mjdrive.scenarios.sweep as sweep_module

    labels = [DEFAULT, "econ-w:T1,i0.2,c3,a0.08,b0"]
    table = pa.table({"controller": labels, "traffic.start_s": [0.0, 0.0],
                      "status": ["completed"] * 2, "nonfinite_count": [0.0, 0.0]})  # fmt: skip
    summary = {"completed": 2, "ended_early": 0, "failed": 0, "runs": 2}
    monkeypatch.setattr(sweep_module, "sweep", lambda spec, out: SimpleNamespace(
        table=table, summary=summary, wall_time_s=1.0))  # fmt: skip
    seen = {}

    def study_rows(case, table, *, figure, **kwargs):
        seen.update(figure=figure, labels=table.column("controller").to_pylist())
        return []

    monkeypatch.setattr(rows_module, "study_rows", study_rows)
    figure = tmp_path / "hwfet.png"
    assert rows_module.main(["--run", "hwfet", "--controller", DEFAULT, "--controller",
                             labels[1], "--no-bound", "--figure", str(figure), "--split",
                             "b0"]) == 0  # fmt: skip
    assert seen == {"figure": figure, "labels": [DEFAULT, "econ-w+b0:T1,i0.2,c3,a0.08,b0"]}
