"""Foot-point solves over the road surface's creases (docs/roads.md, "Creases").

`crease_bands` puts sphere centres 0.25-0.35 m along the surface normal above candidate
creases (a band across each, wide enough to hold the ridge's wedge of centres whose closest
point is the crease itself), starts each solve 3 cm to either side, and counts the solves
that do not converge in the Python (`world.road_contact.foot_points`) and the compiled
(`contact_foot`) solver, with the largest C-to-Python distance of the contact points.
`lk_road_counts` runs `lk-road` and reads the plant's solve counters; `creases=False` withholds
the crease stations from the compiled solver, which is then the solver before the fix on a
road without lane heights (lk-road's public-road).

`ridge_landings` estimates how often a campaign's run met a ridge wedge before the fix.

    python -m mjdrive.scenarios.studies.foot_creases [--lk-road SECONDS] [--campaign]
"""

from __future__ import annotations

import argparse
import ctypes
import warnings
from pathlib import Path

import numpy as np

from mjdrive.vehicle.plant_native import load_plant_library_or_none
from mjdrive.vehicle.wheel_contact import road_args
from mjdrive.world.road_contact import foot_points
from mjdrive.world.road_pack import pack_road

HEIGHTS_M = (0.25, 0.3, 0.35)
START_OFFSET_M = 0.03  # one 2 ms physics step at 54 km/h
ROADS = Path(__file__).resolve().parents[2] / "data" / "roads"


def compiled_foot(lib, args, centre: np.ndarray, s0: float, t0: float):
    """One compiled solve: (iterations, negative if not converged; contact point; normal)."""
    si, ti = ctypes.c_double(s0), ctypes.c_double(t0)
    p, n = np.zeros(3), np.zeros(3)
    c = np.ascontiguousarray(centre, dtype=float)
    it = lib.contact_foot(
        ctypes.byref(args),
        c.ctypes.data,
        ctypes.addressof(si),
        ctypes.addressof(ti),
        p.ctypes.data,
        n.ctypes.data,
    )
    return it, p, n


def crease_bands(road, stations, laterals, axis: int, half_m: float, count: int = 101) -> dict:
    """Bands of centres across the creases at (s, t) for s in `stations`, t in `laterals`:
    along s (`axis` 0, a record station) or along t (1, a lateral crease), +-`half_m`."""
    lib = load_plant_library_or_none()
    packed = pack_road(road)
    args = road_args(packed) if lib is not None and packed is not None else None
    out = dict(solves=0, python_failures=0, c_failures=0, on_crease=0, c_vs_python_m=0.0)
    iterations = []
    u = np.linspace(-half_m, half_m, count)
    for s_b in stations:
        for t_b in laterals:
            f = road.frame(np.array([s_b]), np.array([t_b]))
            along = (f.d_ds if axis == 0 else f.d_dt)[0]
            normal = np.cross(f.d_ds[0], f.d_dt[0])
            along, normal = along / np.linalg.norm(along), normal / np.linalg.norm(normal)
            for h in HEIGHTS_M:
                centres = f.position[0] + h * normal + u[:, None] * along
                for off in (-START_OFFSET_M, START_OFFSET_M):
                    s0 = np.full(count, s_b + (off if axis == 0 else 0.3 * off))
                    t0 = np.full(count, t_b + (off if axis == 1 else 0.3 * off))
                    fp = foot_points(road, centres, s0, t0)
                    out["solves"] += count
                    out["python_failures"] += int(np.sum(~fp.converged))
                    out["on_crease"] += int(np.sum(fp.on_crease))
                    iterations.extend(fp.iterations.tolist())
                    if args is None:
                        continue
                    for i in range(count):
                        it, p, _ = compiled_foot(lib, args, centres[i], s0[i], t0[i])
                        out["c_failures"] += it < 0
                        gap = float(np.linalg.norm(p - fp.position[i]))
                        out["c_vs_python_m"] = max(out["c_vs_python_m"], gap)
    out["mean_iterations"] = round(float(np.mean(iterations)), 2)
    return out


def crease_cases() -> dict[str, dict]:
    """The bands on `public-road` (bank and grade stations, a control away from them, its lane
    borders), on `banked_network.xodr` (crossfall crown, record stations, road ends) and on
    `kerb_road.xodr` (lane-height kinks at the borders of its sloped lanes)."""
    from mjdrive.world.opendrive import load_opendrive
    from mjdrive.world.road_file import load_road

    road = load_road("public-road")
    bank = road.superelevation.s_m[1:-1]
    grade = road.elevation.s_m[1:-1]
    wheels = [-4.4, -2.8, -0.8, 0.8, 2.8, 4.4]  # the wheel tracks of the three lanes
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        net = load_opendrive(ROADS / "banked_network.xodr", route=["1", "2", "3"])
        kerb = load_opendrive(ROADS / "kerb_road.xodr")
    records = np.unique(
        np.concatenate([net.lateral.crossfall.s_m, net.superelevation.s_m, net.elevation.s_m])
    )
    records = records[(records > 1.0) & (records < net.length_m - 1.0)]
    return {
        "public-road: bank stations, +-1 mm along s": crease_bands(road, bank, wheels, 0, 1e-3),
        "public-road: grade stations, +-1 mm along s": crease_bands(road, grade, wheels, 0, 1e-3),
        "public-road: between bank stations (control)": crease_bands(
            road, 0.5 * (bank[:-1] + bank[1:]), wheels, 0, 1e-3
        ),
        "public-road: lane borders t = +-1.8 m, +-20 mm along t": crease_bands(
            road, bank[::4] + 5.0, [-1.8, 1.8], 1, 2e-2
        ),
        "banked_network: crossfall crown t = 0, +-20 mm along t": crease_bands(
            net, np.linspace(20.0, net.length_m - 20.0, 12), [0.0], 1, 2e-2
        ),
        "banked_network: record stations, +-1 mm along s": crease_bands(
            net, records, [-3.0, -1.0, 1.0, 3.0], 0, 1e-3
        ),
        "banked_network: road ends, +-1 mm along s": crease_bands(
            net, [0.0, net.length_m], [-2.0, 2.0], 0, 1e-3
        ),
        # the outer borders of kerb_road's sloped lanes (heights 0 -> 0.3 m over the 3 m
        # shoulder, 0.10 -> 0.20 m over the sidewalk until s = 50 m): kinks at the borders
        "kerb_road: sloped lanes' outer borders, +-20 mm along t": crease_bands(
            kerb, [20.0], [3.2, -5.5], 1, 2e-2
        ),
    }


def lk_road_counts(duration_s: float, *, creases: bool = True) -> dict[str, float]:
    """`lk-road` for `duration_s`: the plant's foot-point solves, iterations per solve, crease
    feet and failures (`creases=False`: the compiled solver without the crease stations)."""
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.runner import ScenarioRun

    run = ScenarioRun(resolve_scenario("lk-road", [f"duration_s={duration_s:g}"]))
    contacts = run.plant.contacts
    if not creases and contacts.args is not None:
        contacts.args.ncs = contacts.args.nct = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        run.run()
    solves, iterated, on_crease = contacts.counts
    return dict(
        solves=solves,
        iterations_per_solve=round(iterated / max(solves, 1), 4),
        on_crease=on_crease,
        failures=contacts.failures,
    )


def ridge_landings(scenario: str, duration_s: float) -> dict[str, float]:
    """Expected physics steps per run on which a wheel centre lies in a bank station's ridge
    wedge (the solves that failed before the fix), from one run's truth trace: per crossing
    of a station whose dphi/ds jump j makes a ridge on the wheel's side (t j < 0), the wedge
    r |t| |j| over the step's travel v dt (r the tire radius, t the wheel's lateral station
    at lane offset +- half the track), summed over the four wheels; and the chance a run
    warns, 1 - exp(-expected). The run uses the solver before the fix, whose failures it
    reports too."""
    from mjdrive.models.sedan_mjcf import PHYSICS_STEP_S
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.runner import ScenarioRun

    run = ScenarioRun(resolve_scenario(scenario, [f"duration_s={duration_s:g}"]))
    contacts = run.plant.contacts
    if contacts.args is not None:
        contacts.args.ncs = contacts.args.nct = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        trace = run.run().trace
    station = trace.column("truth/station_m")
    speed = trace.column("truth/speed_kph") / 3.6
    offset = trace.column("truth/lateral_offset_m") + run.lane.centre_offset_m
    params = run.plant.params
    radius, half_track = params.tire.radius_m, 0.5 * params.chassis.track_front_m
    bank = run.plant.road.superelevation
    expected = 0.0
    for s_b, jump in zip(bank.s_m[1:], np.diff(bank.coefficients[:, 1]), strict=True):
        if jump == 0.0 or not station[0] <= s_b <= station[-1]:
            continue
        i = int(np.searchsorted(station, s_b))
        for t in (offset[i] + half_track, offset[i] - half_track):
            if t * jump < 0.0:  # a ridge on this side: both axles cross it
                wedge = radius * abs(t) * abs(jump)
                expected += 2.0 * min(1.0, wedge / (speed[i] * PHYSICS_STEP_S))
    return dict(
        expected_failing_steps=round(float(expected), 4),
        chance_a_run_warns=round(1.0 - float(np.exp(-expected)), 4),
        failures_this_run=contacts.failures,
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lk-road", type=float, default=0.0, metavar="SECONDS")
    parser.add_argument(
        "--campaign", action="store_true", help="robust-est-road's run (est-road, 130 s)"
    )
    a = parser.parse_args(argv)
    if a.campaign:
        print(f"est-road 130 s, ridge landings: {ridge_landings('est-road', 130.0)}")
    for name, r in crease_cases().items():
        print(f"{name}: {r}")
    if a.lk_road > 0:
        for flag in (False, True):
            label = "with crease stations" if flag else "without (the solver before)"
            print(f"lk-road {a.lk_road:g} s, {label}: {lk_road_counts(a.lk_road, creases=flag)}")


if __name__ == "__main__":
    main()
