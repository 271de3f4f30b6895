"""The `mjdrive` command line: list, run, view, road, validate, bench, reproduce, sweep.

Speeds and angles are shown in km/h and degrees here (the edge); everything below is SI.
Known bad input prints one clear `mjdrive: error: ...` line and exits 2, without a traceback.
Ctrl-C exits 130 and SIGTERM 143, a run leaving its partial outputs (`scenarios.cli_guard`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mjdrive.scenarios import cli_guard

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def _known_errors() -> tuple[type[BaseException], ...]:
    from mjdrive.models.engine_map import EngineMapError
    from mjdrive.models.params import ParameterError
    from mjdrive.scenarios.config import ScenarioError
    from mjdrive.scenarios.schedule import ScheduleError
    from mjdrive.world.road_file import RoadFileError
    from mjdrive.world.road_limits import RoadLimitError

    return (
        ScenarioError,
        ParameterError,
        RoadFileError,
        ScheduleError,
        EngineMapError,
        RoadLimitError,
        cli_guard.UsageError,
    )


def _cmd_list(_: argparse.Namespace) -> int:
    from mjdrive.scenarios.component_specs import print_components
    from mjdrive.scenarios.config import (
        builtin_components,
        builtin_scenario_names,
        resolve_scenario,
    )
    from mjdrive.world.road_file import builtin_road_names

    print("scenarios:")
    for name in builtin_scenario_names():
        print(f"  {name:<24} {resolve_scenario(name)['description']}")
    print("roads:")
    for name in builtin_road_names():
        print(f"  {name}")
    print_components(builtin_components())
    return 0


def _progress(now_s: float, duration_s: float) -> None:
    print(f"\r  {now_s:7.1f} / {duration_s:.0f} s simulated", end="", file=sys.stderr, flush=True)


def _cmd_run(args: argparse.Namespace) -> int:
    from mjdrive.scenarios.comparison import run_comparison
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.run_folder import claim_folder, claimed_folder

    cli_guard.check_seed(args.seed)
    cli_guard.check_duration(args.duration)
    overrides = list(args.set or [])
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    if args.duration is not None:
        overrides.append(f"duration_s={args.duration}")
    scenario = resolve_scenario(args.scenario, overrides)
    folder = Path(args.out) if args.out else Path("runs") / scenario["name"]
    progress = _progress if sys.stderr.isatty() or scenario["duration_s"] > 60 else None
    if scenario["kind"] == "model-check":
        from mjdrive.scenarios.studies.model_check_run import run_model_check_scenario

        with claim_folder(folder):
            print(run_model_check_scenario(scenario, folder).summary)
        return 0
    try:
        outputs = run_comparison(
            scenario, folder, progress=progress, record=not args.no_rerun, background_report=True
        )
    except KeyboardInterrupt as exc:
        print("\n" + cli_guard.interrupt_message(exc, claimed_folder(exc)), file=sys.stderr)
        return cli_guard.exit_code(exc)
    if progress is not None:
        print(file=sys.stderr)
    print(outputs.summary)
    if args.spawn and not args.no_rerun:
        from mjdrive.scenarios.overlay import view_files  # rerun: imported only to view
        from mjdrive.scenarios.recording import open_viewer

        open_viewer(view_files([folder]))
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from mjdrive.scenarios.overlay import view_files
    from mjdrive.scenarios.recording import open_viewer

    files = view_files([Path(f) for f in args.run_dirs])
    if args.print_only:
        print("\n".join(str(f) for f in files))
    else:
        open_viewer(files)
    return 0


def _cmd_road(args: argparse.Namespace) -> int:
    from mjdrive.world.road_file import load_road
    from mjdrive.world.sampling import sample_road

    cli_guard.check_output_file(args.json, "--json")
    if str(args.road).endswith(".xodr"):
        from mjdrive.world.network_listing import format_network, network_dict
        from mjdrive.world.opendrive import route_road
        from mjdrive.world.opendrive_network import load_network

        net = load_network(args.road)
        if not args.route and len(net.roads) > 1:
            if args.json:
                Path(args.json).write_text(json.dumps(network_dict(net), indent=1) + "\n")
                print(f"{net.file}: network listing written to {args.json}")
            else:
                print(format_network(net))
            return 0
        road = route_road(net, route=args.route.split(",") if args.route else None, lane=args.lane)
    else:
        road = load_road(args.road)
    samples = sample_road(road, args.step)
    if args.json:
        Path(args.json).write_text(json.dumps(samples.to_json_dict(), indent=1) + "\n")
        print(
            f"{road.name}: {road.length_m:.1f} m, {len(samples.to_json_dict()['samples'])} "
            f"samples written to {args.json}"
        )
    else:
        print(samples.format_table())
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from mjdrive.vehicle.validation import format_table, rows_to_json, run_validation

    cli_guard.check_output_file(args.json, "--json")
    rows = run_validation(quick=args.quick)
    print(format_table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows_to_json(rows), indent=2) + "\n")
    return 0 if all(r.passed for r in rows) else 1


def _cmd_bench(args: argparse.Namespace) -> int:
    from mjdrive.benchmarks.collect import format_bench_table, run_benchmarks

    cli_guard.check_output_file(args.json, "--json")
    results = run_benchmarks(only=args.only)
    print(format_bench_table(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from mjdrive.scenarios.studies.reproduce import run_reproduction

    cli_guard.check_output_file(args.output, "--output")
    table = run_reproduction(output=Path(args.output), quick=args.quick, cases=args.case)
    print(table)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mjdrive",
        description="MuJoCo vehicle testbed for disturbance-aware driver assistance.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list built-in scenarios, roads and components").set_defaults(
        func=_cmd_list
    )

    run = sub.add_parser("run", help="run a scenario (built-in name or TOML path)")
    run.add_argument("scenario")
    run.add_argument("--out", help="output folder (default runs/NAME)")
    run.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario field, e.g. --set road.file=my.xodr",
    )
    run.add_argument(
        "--seed", type=int, metavar="N", help="random seed (>= 0) of sensor noise and traffic"
    )
    run.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="simulated seconds (> 0); a run still ends early at the road's or lead trace's end",
    )
    run.add_argument("--no-rerun", action="store_true", help="do not write recording.rrd")
    run.add_argument("--spawn", action="store_true", help="open the rerun viewer afterwards")
    run.set_defaults(func=_cmd_run)

    view = sub.add_parser(
        "view", help="open runs in the rerun viewer, named, with their quantities overlaid"
    )
    view.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run or comparison folders")
    view.add_argument(
        "--print-only", action="store_true", help="print the files instead of opening the viewer"
    )
    view.set_defaults(func=_cmd_view)

    road = sub.add_parser("road", help="sample a road (TOML, .xodr or built-in name)")
    road.add_argument("road")
    road.add_argument(
        "--step",
        type=float,
        default=10.0,
        metavar="M",
        help="station step between samples in metres (default 10; at most 1,000,000 samples)",
    )
    road.add_argument("--json", metavar="PATH", help="write the samples to this JSON file")
    road.add_argument(
        "--route", metavar="IDS", help="an .xodr network: sample the route through these road ids"
    )
    road.add_argument("--lane", type=int, metavar="ID", help="the route's start lane (e.g. -1)")
    road.set_defaults(func=_cmd_road)

    validate = sub.add_parser("validate", help="validate the plant against closed-form references")
    validate.add_argument("--json", metavar="PATH", help="write the rows to this JSON file")
    validate.add_argument("--quick", action="store_true", help="shortened manoeuvres")
    validate.set_defaults(func=_cmd_validate)

    from mjdrive.benchmarks.collect import BENCHMARKS

    bench = sub.add_parser(
        "bench",
        help="run the benchmarks",
        description=f"Run the benchmarks: {', '.join(BENCHMARKS)}.",
    )
    bench.add_argument(
        "only",
        nargs="*",
        metavar="NAME",
        help=f"benchmarks to run: {', '.join(BENCHMARKS)} (default: all)",
    )
    bench.add_argument("--json", metavar="PATH", help="write the results to this JSON file")
    bench.set_defaults(func=_cmd_bench)

    reproduce = sub.add_parser("reproduce", help="reproduce the thesis's numbers")
    reproduce.add_argument(
        "--output",
        default="docs/results.md",
        metavar="PATH",
        help="Markdown file to write (default docs/results.md; its folder must exist)",
    )
    reproduce.add_argument(
        "--quick", action="store_true", help="shortened cases, without the long ACC runs"
    )
    reproduce.add_argument(
        "--case",
        action="append",
        metavar="NAME",
        help="run only this case (repeatable) and keep the other sections of the output file",
    )
    reproduce.set_defaults(func=_cmd_reproduce)

    from mjdrive.scenarios.sweep.command import add_parser as add_sweep_parser

    add_sweep_parser(sub)
    return parser


def _show_warning(message, category, *_args, **_kwargs) -> None:
    """Warnings (e.g. OpenDRIVE elements not read) as one plain line on stderr."""
    print(f"mjdrive: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    import warnings

    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.showwarning = _show_warning
    try:
        with cli_guard.terminate_as_interrupt():
            return args.func(args)
    except _known_errors() as exc:
        print(f"mjdrive: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        what = "terminated (SIGTERM)" if isinstance(exc, cli_guard.Terminated) else "interrupted"
        print(f"\nmjdrive: {what}", file=sys.stderr)
        return cli_guard.exit_code(exc)


if __name__ == "__main__":
    sys.exit(main())
