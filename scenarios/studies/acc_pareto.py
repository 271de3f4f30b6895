"""The fair ACC comparison of issue 19: Pareto fronts of fuel against RMS gap error.

One LQ and one NMPC weight set can be compared at any fuel by trading gap error, so each
controller *family* is swept over its weights (`mjdrive sweep acc-pareto`,
scenarios/sweeps/acc-pareto.toml) on the same 30 s windows of the measured FHWA platoon trace,
and compared on its front:

- a point is one controller setting (a label `FAMILY:...` of the campaign's `controller` axis);
  its fuel is the plant's `fuel_g` summed over the windows and its RMS gap error the pooled
  RMS, sqrt(mean over windows of gap_err_rms_m^2) (equal windows: the RMS over all samples);
- a family's front is its non-dominated points (no other point has less or equal fuel and less
  or equal gap error, one of them strictly), ordered by gap error; between vertices the front is
  linear (a mix of the two settings, window by window);
- the saving of a family is read at equal RMS gap error on the fronts: at the reference gap
  error g* (the reference family's default setting, clipped into the gap errors both fronts
  cover), both fronts are interpolated, window by window with the same mixing weights, so the
  pooled saving and the distribution over windows (worst window, share worse) agree;
- minimum time gap, peak jerk and braking onsets are those of the front vertex nearest g*;
  the braking lead is the median over the reference's onsets from `ONSET_FROM_S` into a
  window, each matched to the other's nearest onset (sec. 5.4.3).

A family is the label prefix; adding a controller is one `Family(...)` line in `FAMILIES` plus
its weight points in the spec (docs/acc-pareto.md).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from mjdrive.control.acc_evaluation import braking_lead_s
from mjdrive.scenarios.studies.acc_rows import TARGET_FUEL_SAVING_PCT, THESIS_FUEL_SAVING_PCT

CONTROLLER_AXIS = "controller"
WINDOW_AXIS = "traffic.start_s"
# Braking onsets are matched (control.acc_evaluation.braking_lead_s) from this far into a
# window only: its default matching window, so an NMPC could have braked that much earlier
# (an onset at the window's first step, the front already braking, measures nothing).
ONSET_FROM_S = 5.0
BOUND_SHARE = 0.5  # issue 19: a family saves at least half of the whole-window bound


@dataclass(frozen=True, slots=True)
class Family:
    """A controller family: its label prefix in the campaign, how the report names it, its
    colour, the saving it must reach against the reference at equal gap error (None: none)
    and, for the reference, the label of its default setting (which fixes g*)."""

    name: str
    title: str
    colour: str
    target_saving_pct: float | None = None
    default: str = ""


REFERENCE = "lq"
FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family("lq", "LQ (eq. 5.24)", "tab:blue", default="lq:g0.05,v0.1"),
        Family("nmpc", "thesis NMPC, ch. 4 prediction", "tab:orange", THESIS_FUEL_SAVING_PCT),
        Family("nmpc-v2v", "thesis NMPC, V2V plan", "tab:green", TARGET_FUEL_SAVING_PCT),
        Family("econ", "economic NMPC, ch. 4 prediction", "tab:red", THESIS_FUEL_SAVING_PCT),
        Family("econ-v2v", "economic NMPC, V2V plan", "tab:purple", TARGET_FUEL_SAVING_PCT),
        # the same with the front car's small wander taken as noise (`lead_wander_mps`)
        Family("econ-w", "economic NMPC, ch. 4, wander as noise", "tab:brown",
               THESIS_FUEL_SAVING_PCT),
        Family("econ-v2v-w", "economic NMPC, V2V, wander as noise", "tab:pink",
               TARGET_FUEL_SAVING_PCT),
        # the same with two SQP iterations, labels `...,s2` read apart (`split_suffix`)
        Family("econ-w+s2", "economic NMPC, ch. 4, wander, two SQP iterations", "tab:olive",
               THESIS_FUEL_SAVING_PCT),
        Family("econ-v2v-w+s2", "economic NMPC, V2V, wander, two SQP iterations", "tab:cyan",
               TARGET_FUEL_SAVING_PCT),
        # the wander families with the corridor's floor at the desired time gap, `...,b0`
        Family("econ-w+b0", "economic NMPC, ch. 4, wander, floor at the desired gap", "darkred",
               THESIS_FUEL_SAVING_PCT),
        Family("econ-v2v-w+b0", "economic NMPC, V2V, wander, floor at the desired gap",
               "indigo", TARGET_FUEL_SAVING_PCT),
    )
}


@dataclass(frozen=True)
class Point:
    """One controller setting over the common windows (arrays in window order)."""

    label: str
    fuel_g: np.ndarray
    gap_err_rms_m: np.ndarray
    min_time_gap_s: np.ndarray
    peak_jerk_mps3: np.ndarray
    brake_onsets_s: tuple[tuple[float, ...], ...]

    @property
    def family(self) -> str:
        return family_of(self.label)

    @property
    def pooled_fuel_g(self) -> float:
        return float(np.sum(self.fuel_g))

    @property
    def pooled_gap_m(self) -> float:
        return float(np.sqrt(np.mean(self.gap_err_rms_m**2)))


def family_of(label: str) -> str:
    return label.split(":", 1)[0]


@dataclass(frozen=True)
class Campaign:
    """A campaign's points by family, on the windows every setting completed."""

    windows: tuple[str, ...]  # window ids (`window_ids`)
    points: dict[str, list[Point]]
    dropped_windows: tuple[str, ...] = ()  # a setting failed there or has no row: left out for all


def _floats(table, name: str) -> np.ndarray:
    if name not in table.column_names:
        return np.full(table.num_rows, math.nan)
    return np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=float)


def window_ids(table, keys: tuple[str, ...] = (WINDOW_AXIS,)) -> list[str]:
    """Each row's window: its values of the window axes `keys`, joined by '@' ('211',
    'car3@211' for keys ('front', 'traffic.start_s'))."""
    for column in (*keys, CONTROLLER_AXIS, "status"):
        if column not in table.column_names:
            raise ValueError(f"acc_pareto: the runs table has no '{column}' column")
    columns = [table.column(k).to_pylist() for k in keys]
    return ["@".join(f"{v:g}" if isinstance(v, float) else str(v) for v in values)
            for values in zip(*columns, strict=True)]  # fmt: skip


def merge_tables(tables):
    """One runs table of several campaigns on the same windows: a controller family in a later
    table replaces that family's rows of the earlier ones (a campaign that reruns only the
    economic settings is analysed with the LQ and thesis rows of an earlier one). Columns
    missing from a table are null there."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if not tables:
        raise ValueError("acc_pareto: no table to merge")
    kept = []
    for i, table in enumerate(tables):
        later = {family_of(lab) for t in tables[i + 1 :]
                 for lab in t.column(CONTROLLER_AXIS).to_pylist()}  # fmt: skip
        families = pc.list_element(pc.split_pattern(table.column(CONTROLLER_AXIS), ":"), 0)
        replaced = pc.is_in(families, pa.array(sorted(later), type=pa.string()))
        kept.append(table.filter(pc.invert(replaced)))
    return pa.concat_tables(kept, promote_options="permissive")


def split_suffix(table, suffix: str):
    """The runs table with every label ending in ",`suffix`" moved to a family of its own,
    "FAMILY+SUFFIX:..." (a setting added to a family, e.g. `,s2`, read on its own front)."""
    import pyarrow as pa

    if not suffix or "," in suffix or ":" in suffix:
        raise ValueError(f"acc_pareto: a label suffix is a word without ',' or ':', got {suffix!r}")
    labels = [lab.replace(":", f"+{suffix}:", 1) if lab.endswith(f",{suffix}") else lab
              for lab in table.column(CONTROLLER_AXIS).to_pylist()]  # fmt: skip
    i = table.column_names.index(CONTROLLER_AXIS)
    return table.set_column(i, CONTROLLER_AXIS, pa.array(labels, type=pa.string()))


def campaign_points(table, window_keys: tuple[str, ...] = (WINDOW_AXIS,)) -> Campaign:
    """Points of a runs table (pyarrow) of the acc-pareto campaign; a window where any setting
    did not complete (or has a non-finite fuel or gap error) is dropped for every setting."""
    windows = window_ids(table, window_keys)
    labels = table.column(CONTROLLER_AXIS).to_pylist()
    ok = np.array([s == "completed" for s in table.column("status").to_pylist()])
    metrics = {m: _floats(table, m) for m in
               ("fuel_g", "gap_err_rms_m", "min_time_gap_s", "peak_jerk_mps3")}  # fmt: skip
    ok &= np.isfinite(metrics["fuel_g"]) & np.isfinite(metrics["gap_err_rms_m"])
    onsets = (table.column("brake_onsets_s").to_pylist() if "brake_onsets_s" in
              table.column_names else [None] * table.num_rows)  # fmt: skip
    names, all_windows = sorted(set(labels)), list(dict.fromkeys(windows))
    index = {(lab, w): i for i, (lab, w) in enumerate(zip(labels, windows, strict=True))}
    common = [w for w in all_windows if all(ok[index[(n, w)]] if (n, w) in index else False
                                            for n in names)]  # fmt: skip
    if not common:
        raise ValueError("acc_pareto: no window where every controller setting completed")
    points: dict[str, list[Point]] = {
        f: [] for f in FAMILIES if any(family_of(n) == f for n in names)
    }
    for name in names:
        rows = [index[(name, w)] for w in common]
        point = Point(
            label=name,
            **{m: values[rows] for m, values in metrics.items()},
            brake_onsets_s=tuple(tuple(json.loads(onsets[i] or "[]")) for i in rows),
        )
        points.setdefault(point.family, []).append(point)
    dropped = tuple(w for w in all_windows if w not in set(common))
    return Campaign(tuple(common), points, dropped)


def pareto_front(gap_m: np.ndarray, fuel_g: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated points (minimising both), by increasing gap error; along
    the front the fuel strictly decreases. Equal points: the first is kept."""
    gap, fuel = np.asarray(gap_m, dtype=float), np.asarray(fuel_g, dtype=float)
    order = np.lexsort((fuel, gap))  # by gap error, then fuel
    front, best = [], math.inf
    for i in order:
        if fuel[i] < best:
            front.append(int(i))
            best = fuel[i]
    return np.asarray(front, dtype=int)


def bracket(front_gap_m: np.ndarray, gap_m: float) -> tuple[int, int, float] | None:
    """(i, j, w) with gap_m = (1 - w) front_gap[i] + w front_gap[j] on the front's increasing
    gap errors; None outside the front's range."""
    g = np.asarray(front_gap_m, dtype=float)
    if g.size == 0 or not (g[0] - 1e-12 <= gap_m <= g[-1] + 1e-12):
        return None
    j = int(np.clip(np.searchsorted(g, gap_m), 1, max(g.size - 1, 1))) if g.size > 1 else 0
    i = max(j - 1, 0)
    w = 0.0 if g[j] == g[i] else float((gap_m - g[i]) / (g[j] - g[i]))
    return i, j, float(np.clip(w, 0.0, 1.0))


def front_fuel_at(front_gap_m, front_fuel_g, gap_m: float) -> float:
    """The front's fuel at `gap_m` (linear between vertices; NaN outside its range)."""
    b = bracket(np.asarray(front_gap_m, dtype=float), gap_m)
    if b is None:
        return math.nan
    i, j, w = b
    return float((1.0 - w) * front_fuel_g[i] + w * front_fuel_g[j])


def saving_pct(reference_fuel_g: float, fuel_g: float) -> float:
    """Fuel saved against the reference, in % of the reference (> 0: less fuel)."""
    return 100.0 * (reference_fuel_g - fuel_g) / reference_fuel_g


@dataclass(frozen=True)
class Front:
    family: str
    points: list[Point]  # all of the family's settings
    vertices: list[Point]  # the front, by increasing pooled gap error

    @classmethod
    def of(cls, family: str, points: list[Point]) -> Front:
        gap = np.array([p.pooled_gap_m for p in points])
        fuel = np.array([p.pooled_fuel_g for p in points])
        return cls(family, points, [points[i] for i in pareto_front(gap, fuel)])

    @property
    def gap_m(self) -> np.ndarray:
        return np.array([p.pooled_gap_m for p in self.vertices])

    @property
    def fuel_g(self) -> np.ndarray:
        return np.array([p.pooled_fuel_g for p in self.vertices])

    def window_fuel_at(self, gap_m: float) -> np.ndarray:
        """Per-window fuel of the front's mix at pooled gap error `gap_m`."""
        i, j, w = bracket(self.gap_m, gap_m) or (0, 0, math.nan)
        return (1.0 - w) * self.vertices[i].fuel_g + w * self.vertices[j].fuel_g

    def nearest(self, gap_m: float) -> Point:
        return self.vertices[int(np.argmin(np.abs(self.gap_m - gap_m)))]


@dataclass(frozen=True)
class Comparison:
    """A family against the reference at the reference gap error g* (see the module doc)."""

    family: str
    gap_m: float  # g*
    clipped: bool  # g* moved into the range both fronts cover
    saving_pct: float  # pooled
    window_saving_pct: np.ndarray
    best_saving_pct: float  # the largest over the gap errors both fronts cover
    best_gap_m: float
    braking_lead_s: float  # median over matched braking onsets, nearest vertices
    braking_matches: int  # how many onsets were matched
    min_time_gap_s: tuple[float, float]  # (reference, family), minimum over windows
    peak_jerk_mps3: tuple[float, float]  # (reference, family), maximum over windows
    nearest: tuple[str, str] = ("", "")  # the vertices those come from
    windows: tuple[str, ...] = ()  # the ids of window_saving_pct's entries

    @property
    def worst_window_pct(self) -> float:
        return float(np.min(self.window_saving_pct))

    @property
    def share_worse(self) -> float:
        return float(np.mean(self.window_saving_pct < 0.0))


def reference_gap_m(reference: Front, family: str = REFERENCE) -> float:
    """g*: the pooled gap error of the reference family's default setting (its front's
    median vertex when the default was not swept)."""
    default = FAMILIES[family].default if family in FAMILIES else ""
    for p in reference.points:
        if p.label == default:
            return p.pooled_gap_m
    return float(np.median(reference.gap_m))


def compare(reference: Front, other: Front, gap_m: float, windows=()) -> Comparison:
    """`other` against `reference` at pooled gap error `gap_m` (clipped into the overlap of
    both fronts; all NaN when they do not overlap); `windows` names the windows."""
    lo = max(reference.gap_m[0], other.gap_m[0])
    hi = min(reference.gap_m[-1], other.gap_m[-1])
    nan2 = (math.nan, math.nan)
    if lo > hi:
        empty = np.full(1, math.nan)
        return Comparison(other.family, gap_m, True, math.nan, empty, math.nan, math.nan,
                          math.nan, 0, nan2, nan2)  # fmt: skip
    g = float(np.clip(gap_m, lo, hi))
    ref_w, oth_w = reference.window_fuel_at(g), other.window_fuel_at(g)
    window = 100.0 * (ref_w - oth_w) / ref_w
    pooled = saving_pct(float(ref_w.sum()), float(oth_w.sum()))
    grid = np.unique(np.concatenate([reference.gap_m, other.gap_m]))
    grid = grid[(grid >= lo) & (grid <= hi)]
    savings = [saving_pct(front_fuel_at(reference.gap_m, reference.fuel_g, x),
                          front_fuel_at(other.gap_m, other.fuel_g, x)) for x in grid]  # fmt: skip
    best = int(np.argmax(savings))
    ref_p, oth_p = reference.nearest(g), other.nearest(g)
    leads = [
        braking_lead_s((t,), oth_on)
        for ref_on, oth_on in zip(ref_p.brake_onsets_s, oth_p.brake_onsets_s, strict=True)
        for t in ref_on
        if t >= ONSET_FROM_S
    ]
    leads = [x for x in leads if math.isfinite(x)]
    return Comparison(
        family=other.family,
        gap_m=g,
        clipped=not math.isclose(g, gap_m),
        saving_pct=pooled,
        window_saving_pct=window,
        best_saving_pct=float(savings[best]),
        best_gap_m=float(grid[best]),
        braking_lead_s=float(np.median(leads)) if leads else math.nan,
        braking_matches=len(leads),
        min_time_gap_s=(
            float(np.nanmin(ref_p.min_time_gap_s)),
            float(np.nanmin(oth_p.min_time_gap_s)),
        ),  # fmt: skip
        peak_jerk_mps3=(
            float(np.nanmax(ref_p.peak_jerk_mps3)),
            float(np.nanmax(oth_p.peak_jerk_mps3)),
        ),  # fmt: skip
        nearest=(ref_p.label, oth_p.label),
        windows=tuple(windows),
    )


@dataclass(frozen=True)
class ParetoStudy:
    campaign: Campaign
    fronts: dict[str, Front]
    gap_m: float  # g*
    comparisons: dict[str, Comparison]


def analyse(
    table, reference: str = REFERENCE, window_keys: tuple[str, ...] = (WINDOW_AXIS,)
) -> ParetoStudy:
    """Fronts of every family in the table and each against `reference` at g*; a window is
    one value of the `window_keys` axes."""
    campaign = campaign_points(table, window_keys)
    if reference not in campaign.points:
        raise ValueError(f"acc_pareto: the campaign has no '{reference}:' settings")
    fronts = {name: Front.of(name, pts) for name, pts in campaign.points.items()}
    g = reference_gap_m(fronts[reference], reference)
    windows = campaign.windows
    comparisons = {name: compare(fronts[reference], front, g, windows)
                   for name, front in fronts.items() if name != reference}  # fmt: skip
    return ParetoStudy(campaign, fronts, g, comparisons)
