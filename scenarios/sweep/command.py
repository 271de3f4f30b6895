"""`mjdrive sweep SPEC [--workers N] [--scheduler ADDRESS] [--out DIR] [--resume]
[--record worst:K[:METRIC]] [--quick]`: the CLI of scenarios/sweep."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_INTERRUPTED = 130


def add_parser(sub) -> None:
    sweep = sub.add_parser(
        "sweep", help="run a campaign of scenarios on Dask (built-in spec name or TOML path)"
    )
    sweep.add_argument("spec", help="robust-est-road, robust-lk-bank, robust-acc or a .toml")
    sweep.add_argument("--workers", type=int, metavar="N",
                       help="embedded cluster: worker processes (default: one per core); "
                       "with --scheduler: wait for N workers")  # fmt: skip
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="an existing Dask scheduler: tcp://host:8786, tls://...")  # fmt: skip
    sweep.add_argument("--out", metavar="DIR", help="output folder (default runs/sweeps/NAME)")
    sweep.add_argument("--resume", action="store_true",
                       help="skip the runs already in DIR (same spec hash)")  # fmt: skip
    sweep.add_argument("--record", metavar="worst:K[:METRIC]",
                       help="re-run the K worst runs with recordings afterwards")  # fmt: skip
    sweep.add_argument("--quick", action="store_true", help="the spec's shortened version")
    sweep.set_defaults(func=cmd_sweep)


def format_summary(result, metrics: list[str]) -> str:
    s = result.summary
    lines = [
        f"mjdrive sweep {s['name']}: {s['runs']} runs in {result.wall_time_s:.1f} s: "
        f"{s['completed']} completed, {s['ended_early']} ended early, {s['failed']} failed",
        f"  {'metric':<28} {'mean':>10} {'std':>10} {'p5':>10} {'p50':>10} {'p95':>10} "
        f"{'max (run)':>16}",
    ]
    for name in metrics:
        m = s["metrics"].get(name)
        if not m or not m["count"]:
            lines.append(f"  {name:<28} (no completed run has it)")
            continue
        lines.append(
            f"  {name:<28} {m['mean']:10.4g} {m['std']:10.4g} {m['p5']:10.4g} {m['p50']:10.4g} "
            f"{m['p95']:10.4g} {m['max']:10.4g} ({m['max_run']})"
        )
    for failure in s["failures"][:5]:
        lines.append(f"  run {failure['run_id']} {failure['status']}: {failure['reason'][:120]}")
    if len(s["failures"]) > 5:
        lines.append(f"  ... {len(s['failures']) - 5} more in summary.json")
    if s.get("warned"):
        first = s["warnings"][0]
        lines.append(
            f"  {s['warned']} run(s) announced warnings (summary.json 'warnings'); first, run "
            f"{first['run_id']}: {first['warnings'][:120]}"
        )
    lines.append(f"  outputs: {result.folder}/ (runs.parquet, runs.csv, summary.json, "
                 "report.png, sweep.toml)")  # fmt: skip
    lines += [f"  recorded: {path}/" for path in result.recorded]
    return "\n".join(lines)


def cmd_sweep(args: argparse.Namespace) -> int:
    from mjdrive.scenarios.sweep import load_spec, sweep

    spec = load_spec(args.spec)
    if args.quick:
        spec = spec.shortened()
    out = Path(args.out) if args.out else Path("runs") / "sweeps" / spec.name
    try:
        result = sweep(spec, out=out, workers=args.workers, scheduler=args.scheduler,
                       resume=args.resume, record=args.record, progress=True)  # fmt: skip
    except KeyboardInterrupt:
        print(f"\nmjdrive: interrupted; finished runs are in {out}/ (continue with --resume)",
              file=sys.stderr)  # fmt: skip
        return EXIT_INTERRUPTED
    names = list(spec.metrics) or sorted(result.summary["metrics"])[:8]
    print(format_summary(result, names))
    return 0
