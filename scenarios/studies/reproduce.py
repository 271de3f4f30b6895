"""`mjdrive reproduce`: runs the registered reproduction cases and writes `docs/results.md`.

Each case returns rows of (quantity, the thesis's number, ours, the target, met?). Every "ours"
is computed by the run the case names; nothing here is typed in by hand except the thesis's
numbers and the targets, which are quoted from the thesis (digest §6) and the issues.
"""

from __future__ import annotations

import datetime
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class ResultRow:
    case: str
    quantity: str
    thesis: str
    ours: str
    target: str
    met: bool | None  # None: reported, no target


def _plant_validation(quick: bool) -> list[ResultRow]:
    from mjdrive.vehicle.validation import run_validation

    rows = []
    for row in run_validation(quick=quick):
        reported = not math.isfinite(row.reference)  # a report-only row: nothing to compare
        rows.append(
            ResultRow(
                case="plant validation (mjdrive validate)",
                quantity=row.name,
                thesis=_THESIS_PLANT_NOTES.get(row.name.split(" ")[0], "-"),
                ours=f"{row.plant:.4g} {row.unit}"
                + ("" if reported else f" (reference {row.reference:.4g})"),
                target="reported" if reported else f"|error| <= {row.tolerance:.3g} {row.unit}",
                met=None if reported else bool(row.passed),
            )
        )
    return rows


_THESIS_PLANT_NOTES = {
    "coast-down": "F_roll = 191 N (§2.6.1, Fig. 2.11)",
    "braking": "K_b = 210 N/bar (§2.6.1, Fig. 2.12)",
}


def _rows_from(module: str) -> Callable[[bool], list[ResultRow]]:
    """A case whose rows come from `module.reproduction_rows(quick)`."""

    def rows(quick: bool) -> list[ResultRow]:
        import importlib

        return importlib.import_module(module).reproduction_rows(quick)

    return rows


CASES: dict[str, Callable[[bool], list[ResultRow]]] = {
    "plant": _plant_validation,
    "lane": _rows_from("mjdrive.scenarios.studies.lane_rows"),
    "estimation": _rows_from("mjdrive.scenarios.studies.estimation_rows"),
    "traffic": _rows_from("mjdrive.scenarios.traffic_metrics"),
    "acc": _rows_from("mjdrive.scenarios.studies.acc_rows"),
    "faults": _rows_from("mjdrive.scenarios.studies.fault_rows"),
}


def format_results(rows: list[ResultRow]) -> str:
    header = "| case | quantity | thesis | ours | target | met |\n|---|---|---|---|---|---|\n"
    body = "".join(
        f"| {r.case} | {r.quantity} | {r.thesis} | {r.ours} | {r.target} | "
        f"{'-' if r.met is None else ('yes' if r.met else '**no**')} |\n"
        for r in rows
    )
    return header + body


def run_reproduction(*, output: Path, quick: bool = False, cases: list[str] | None = None) -> str:
    rows: list[ResultRow] = []
    for name in cases or list(CASES):
        rows.extend(CASES[name](quick))
    table = format_results(rows)
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    text = (
        "# Reproduction results\n\n"
        f"Written by `mjdrive reproduce{' --quick' if quick else ''}` on {stamp}. Each 'ours' "
        "figure is computed by the run its case names; the thesis's figures are quoted from "
        "the thesis (see ../shared digest §6) and the targets from the issues.\n\n" + table
    )
    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = output.with_name(f".{output.name}.tmp")
    tmp.write_text(text)
    tmp.replace(output)
    return table
