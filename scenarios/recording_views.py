"""The recording's default blueprint: what a reviewer needs first, the rest in tabs.

`layout_for(kind, series)` plans the plots from the series a recording holds; `blueprint()`
turns the plan into rerun's blueprint API. Every plot holds one unit (named in its title, as
rerun's axes carry no label), shows the whole run (no scrolling window) and colours its
series itself: truth, estimate, the +/-2 sigma band and the error in their fixed colours,
other series in distinct palette colours (`scenarios.recording_style`).

The first tab ("overview") puts the 3D scene (a camera that follows the car, the whole road
one tab away; the trail up to the time cursor) beside the scenario's main quantity, first and
largest: the lateral offset for lane keeping and plain drives, grade and bank errors for
estimation, the gap against the desired gap for ACC.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import rerun as rr
import rerun.blueprint as rrb

from mjdrive.scenarios import recording_style as st

TIMELINE = "sim_time"
EGO_ENTITY = "world/ego/chassis"
# The follow view's frame: the car's position and heading, level (grade and bank stay visible).
# Rerun's eye tracking follows the car between frames when it plays; with the view's origin on
# this rig the eye also stands behind the car after a jump of the time cursor (a screenshot).
FOLLOW_RIG = "world/ego/follow"


@dataclass(frozen=True, slots=True)
class Plot:
    """One time-series plot: its title (with the unit) and the series entities it holds."""

    title: str
    unit: str
    entities: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Layout:
    kind: str
    main: tuple[Plot, ...]
    tabs: tuple[tuple[str, tuple[Plot, ...]], ...]
    events: bool


def scenario_kind(scenario: dict) -> str:
    """acc, lane, estimation or drive, from the scenario's stack."""
    stack = scenario.get("stack", {})
    if str(stack.get("longitudinal", "")).startswith("acc"):
        return "acc"
    if stack.get("lateral") in ("rhsc", "lqr"):
        return "lane"
    if stack.get("estimator", "none") != "none":
        return "estimation"
    return "drive"


def _plot(title: str, candidates: list[str], series: set[str]) -> Plot | None:
    present = tuple(e for e in candidates if e in series)
    if not present:
        return None
    units = {st.series_unit(e) for e in present}
    if len(units) != 1:
        raise ValueError(f"plot '{title}' would mix units {sorted(units)}: {present}")
    unit = units.pop()
    return Plot(title=st.titled(title, unit), unit=unit, entities=present)


def estimate_plots(name: str, series: set[str]) -> list[Plot]:
    """An estimate against truth with its band, and its error with the band around zero."""
    label = st.label_of(name)
    quantity = [
        f"estimates/{name}/{p}" for p in ("truth", "estimate", "two_sigma_high", "two_sigma_low")
    ]
    error = [f"errors/{name}/{p}" for p in ("error", "two_sigma_high", "two_sigma_low")]
    # Without truth (announced by the recording) there is no error plot.
    plots = [_plot(label, quantity, series), _plot(f"{label} error", error, series)]
    return [p for p in plots if p is not None]


def by_unit(prefix: str, names: list[str]) -> list[Plot]:
    """One plot per unit for a group of channels (flags apart, positions apart)."""
    groups: dict[str, list[str]] = defaultdict(list)
    for name in names:
        leaf = name.rsplit("/", 1)[-1]
        if st.is_flag(name):
            key = "flags"
        elif leaf in ("station_m", "x_m", "y_m", "z_m"):
            key = "position"
        else:
            key = st.series_unit(name)
        groups[key].append(name)
    plots = []
    for key, members in sorted(groups.items()):
        name = f"{prefix}: {key}" if key in ("flags", "position") else prefix
        plot = _plot(name, members, set(members))
        if plot is not None:
            plots.append(plot)
    return plots


def _estimate_names(series: set[str], *, predictions: bool) -> list[str]:
    names = sorted({e.split("/")[1] for e in series if e.startswith("estimates/")})
    return [n for n in names if n.startswith("pred_") == predictions]


def _main(kind: str, series: set[str]) -> list[Plot | None]:
    offset = _plot("lateral offset", ["truth/lateral_offset_m", "control/target_offset_m"], series)
    steering = _plot(
        "steering wheel", ["commands/steering_wheel_deg", "truth/steering_wheel_deg"], series
    )
    if kind == "estimation":
        grade, bank = estimate_plots("grade_deg", series), estimate_plots("bank_deg", series)
        return [*grade[1:], *bank[1:], *grade[:1], *bank[:1]]  # the errors first
    if kind == "acc":
        gap = ["traffic/front_gap_m", "control/acc_desired_gap_m", "radar/front_range_m"]
        return [
            _plot("gap and desired gap", [*gap, "acc/braking_onset_gap_m"], series),
            _plot("time gap", ["traffic/time_gap_s"], series),
            _plot(
                "relative speed",
                ["traffic/relative_speed_mps", "radar/front_range_rate_mps"],
                series,
            ),
            _plot("acceleration", ["commands/acceleration_mps2", "truth/ax_mps2"], series),
        ]
    heading = _plot("heading error", ["truth/heading_error_deg"], series)
    bank = estimate_plots("bank_deg", series)[:1] if kind == "lane" else []
    speed = _plot("speed", ["truth/speed_kph"], series)
    return [offset, heading, *bank, steering if kind == "lane" else speed]


def layout_for(kind: str, series: set[str]) -> Layout:
    """The plan of every view from the recording's series entity paths."""
    main = tuple(p for p in _main(kind, series) if p is not None)

    def group(prefix: str) -> list[str]:
        return sorted(e for e in series if e.startswith(prefix + "/"))

    tabs: list[tuple[str, list[Plot]]] = []
    estimates = [
        p for n in _estimate_names(series, predictions=False) for p in estimate_plots(n, series)
    ]
    tabs.append(("estimates", estimates))
    fan = sorted(e for e in series if e.startswith("lead/fan/"))
    prediction = [
        _plot("front-vehicle speed and its predictions", [*fan, "lead/measured_speed_mps"], series)
    ]
    prediction += [
        p for n in _estimate_names(series, predictions=True) for p in estimate_plots(n, series)
    ]
    tabs.append(("prediction", [p for p in prediction if p is not None]))
    innovations = sorted({e.split("/")[1] for e in group("innovations")})
    bands = ("value", "plus_3sigma", "minus_3sigma")
    innovation_plots = [
        _plot(f"innovation {st.label_of(n)}", [f"innovations/{n}/{k}" for k in bands], series)
        for n in innovations
    ]
    tabs.append(("innovations", [p for p in innovation_plots if p is not None]))
    for prefix, title in (
        ("control", "controller"),
        ("traffic", "traffic"),
        ("radar", "radar"),
        ("commands", "commands"),
        ("sensors", "sensors"),
        ("truth", "truth"),
    ):
        tabs.append((title, by_unit(title, group(prefix))))
    # injected faults (truth, for scoring) beside what the stack flagged (docs/faults.md)
    tabs.append(("sensor faults", by_unit("faults", group("faults") + group("detect"))))
    return Layout(
        kind=kind,
        main=main,
        tabs=tuple((name, tuple(plots)) for name, plots in tabs if plots),
        events="events" in series,
    )


def _style(entity: str, index: int):
    """The series' colour, width and legend name, as a per-view override."""
    part = entity.rsplit("/", 1)[-1]
    if entity.startswith(("estimates/", "errors/")):
        colour, width, name = {
            "truth": (st.TRUTH, 2.0, "truth"),
            "estimate": (st.ESTIMATE, 2.0, "estimate"),
            "error": (st.ERROR, 2.0, "estimate - truth"),
            "two_sigma_high": (st.BAND, 1.0, "+2σ"),
            "two_sigma_low": (st.BAND, 1.0, "-2σ"),
        }[part]
        return rr.SeriesLines(colors=[colour], widths=[width], names=[name])
    if entity.startswith("lead/fan/"):
        method = entity.split("/")[2]
        colour = st.METHOD_COLOURS.get(method, st.PALETTE[index % len(st.PALETTE)])
        return rr.SeriesLines(colors=[colour], widths=[1.0], names=[f"{method} +{part}"])
    if entity == "lead/measured_speed_mps":
        return rr.SeriesLines(colors=[st.MEASURED], widths=[3.5], names=["measured speed"])
    if entity == "acc/braking_onset_gap_m":
        return rr.SeriesPoints(colors=[st.ERROR], marker_sizes=[6.0], names=["braking onset"])
    if entity.startswith("innovations/"):
        band = part != "value"
        return rr.SeriesLines(
            colors=[st.BAND if band else st.ESTIMATE],
            widths=[1.0 if band else 1.5],
            names=[{"value": "innovation", "plus_3sigma": "+3σ", "minus_3sigma": "-3σ"}[part]],
        )
    colour = st.PALETTE[index % len(st.PALETTE)]
    name = f"{entity.split('/')[0]}: {st.label_of(entity)}"
    if st.is_flag(entity):
        return rr.SeriesPoints(colors=[colour], marker_sizes=[2.0], names=[name])
    # Noisy measurements (radar) thin, so that the truth they measure stays visible beneath.
    width = 1.0 if entity.startswith(("radar/", "sensors/")) else 2.0
    return rr.SeriesLines(colors=[colour], widths=[width], names=[name])


def time_series_view(plot: Plot, *, duration_s: float) -> rrb.TimeSeriesView:
    """One plot over the whole run, its series styled by `_style`."""
    return rrb.TimeSeriesView(
        name=plot.title,
        origin="/",
        contents=[f"+ /{e}" for e in plot.entities],
        overrides={e: _style(e, i) for i, e in enumerate(plot.entities)},
        axis_x=rrb.TimeAxis(
            view_range=rrb.TimeRange(
                start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
                end=rrb.TimeRangeBoundary.absolute(seconds=max(duration_s, 1e-3)),
            )
        ),
        time_ranges=rrb.VisibleTimeRange(
            TIMELINE, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
        ),
        plot_legend=rrb.PlotLegend(corner="LeftTop"),
    )


def follow_camera(*, distance_m: float = 12.0) -> rrb.EyeControls3D:
    """An orbit eye behind, left of and above the car, in the frame of `FOLLOW_RIG` (the car's
    position and heading, level), tracking the ego (rerun's eye tracking)."""
    return rrb.EyeControls3D(
        kind="Orbital",
        tracking_entity=EGO_ENTITY,
        position=(-distance_m, 0.35 * distance_m, 0.4 * distance_m),
        look_target=(4.0, 0.0, 0.6),
        eye_up=(0.0, 0.0, 1.0),
    )


def scene_views(*, trail: str, camera: rrb.EyeControls3D | None) -> rrb.Tabs:
    """The 3D scene twice: a camera following the car (default) and the whole road."""
    trail_range = rrb.VisibleTimeRange(
        TIMELINE,
        start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(seconds=0.0),
    )
    follow = rrb.Spatial3DView(
        name="3D: following the car",
        origin=FOLLOW_RIG,
        contents="/world/**",
        eye_controls=camera or follow_camera(),
        overrides={trail: trail_range},
        line_grid=rrb.LineGrid3D(visible=False),
    )
    overview = rrb.Spatial3DView(
        name="3D: whole road",
        origin="world",
        overrides={trail: trail_range},
        line_grid=rrb.LineGrid3D(visible=False),
    )
    return rrb.Tabs(follow, overview, active_tab=0)


def _column(plots: tuple[Plot, ...], duration_s: float, *, large: int) -> rrb.Vertical:
    """Plots one above the other, the first `large` of them (the main quantity) taller."""
    views = [time_series_view(p, duration_s=duration_s) for p in plots]
    shares = [(3.0 if large == 1 else 2.0) if i < large else 1.0 for i in range(len(views))]
    return rrb.Vertical(*views, row_shares=shares)


def blueprint(
    layout: Layout, *, duration_s: float, trail: str, camera: rrb.EyeControls3D | None = None
) -> rrb.Blueprint:
    """The default blueprint: overview tab (3D + main plots), then one tab per group."""
    main_column = _column(layout.main, duration_s, large=2 if layout.kind == "estimation" else 1)
    if layout.events and layout.kind == "acc":
        main_column = rrb.Vertical(
            main_column, rrb.TextLogView(name="events", origin="events"), row_shares=[5.0, 1.0]
        )
    overview = rrb.Horizontal(
        scene_views(trail=trail, camera=camera),
        main_column,
        column_shares=[1.0, 1.2],
        name="overview",
    )
    tabs: list[rrb.Container | rrb.View] = [overview]
    for name, plots in layout.tabs:
        views = [time_series_view(p, duration_s=duration_s) for p in plots]
        tabs.append(rrb.Grid(*views, name=name))
    if layout.events:
        tabs.append(rrb.TextLogView(name="events", origin="events"))
    return rrb.Blueprint(rrb.Tabs(*tabs, active_tab=0), collapse_panels=True)
