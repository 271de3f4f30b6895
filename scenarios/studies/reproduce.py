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

from mjdrive.scenarios.config import ScenarioError
from mjdrive.scenarios.run_folder import atomic_write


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
    "traffic": _rows_from("mjdrive.scenarios.studies.traffic_rows"),
    "acc": _rows_from("mjdrive.scenarios.studies.acc_rows"),
    "contact": _rows_from("mjdrive.scenarios.studies.contact_rows"),
    "opendrive": _rows_from("mjdrive.scenarios.studies.opendrive_rows"),
    "sweep": _rows_from("mjdrive.scenarios.studies.sweep_rows"),
    "recorded": _rows_from("mjdrive.scenarios.studies.recorded_rows"),
    "faults": _rows_from("mjdrive.scenarios.studies.fault_rows"),
    "acc-pareto": _rows_from("mjdrive.scenarios.studies.acc_pareto_rows"),
}


def _cell(text: str) -> str:
    """A table cell: a `|` inside it (|offset|) is escaped so it does not split the row."""
    return text.replace("|", "\\|")


def format_results(rows: list[ResultRow]) -> str:
    header = "| case | quantity | thesis | ours | target | met |\n|---|---|---|---|---|---|\n"
    body = "".join(
        "| "
        + " | ".join(_cell(c) for c in (r.case, r.quantity, r.thesis, r.ours, r.target))
        + f" | {'-' if r.met is None else ('yes' if r.met else '**no**')} |\n"
        for r in rows
    )
    return header + body


_INTRO = (
    "# Reproduction results\n\n"
    "Written by `mjdrive reproduce`, one section per case, each with the command and the time "
    "that computed it (`mjdrive reproduce --case NAME` rewrites one section and keeps the "
    "others). Each 'ours' figure is computed by the run its row names; the thesis's figures "
    "are quoted from the thesis (see ../shared digest §6) and the targets from the issues.\n"
)
_SECTION = "## case "


def _sections(text: str) -> dict[str, str]:
    """The case sections of an existing results file, by case name (whole text of each)."""
    parts = text.split("\n" + _SECTION)
    sections = {}
    for part in parts[1:]:
        name = part.split(":", 1)[0].strip().strip("`")
        sections[name] = _SECTION + part.rstrip("\n") + "\n"
    return sections


def run_reproduction(*, output: Path, quick: bool = False, cases: list[str] | None = None) -> str:
    """Run `cases` (all by default) and write `output`: their sections anew, the sections of
    cases not run kept from the existing file (each with its own stamp). Returns the new
    rows as one table."""
    names = cases or list(CASES)
    unknown = [n for n in names if n not in CASES]
    if unknown:
        known = ", ".join(CASES)
        raise ScenarioError(f"reproduce --case: unknown case(s) {unknown}; known: {known}")
    new: dict[str, str] = {}
    all_rows: list[ResultRow] = []
    for name in names:
        rows = CASES[name](quick)
        all_rows.extend(rows)
        stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
        command = f"mjdrive reproduce --case {name}{' --quick' if quick else ''}"
        new[name] = f"{_SECTION}`{name}`: `{command}`, {stamp}\n\n{format_results(rows)}"
    # read now, not at the start: another `--case` run may have written its section meanwhile
    kept = _sections(output.read_text()) if output.exists() and cases else {}
    body = "\n".join(new.get(n) or kept[n] for n in CASES if n in new or n in kept)
    output.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(output, lambda tmp: tmp.write_text(_INTRO + "\n" + body))
    return format_results(all_rows)
