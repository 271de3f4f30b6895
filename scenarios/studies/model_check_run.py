"""`mjdrive run model-check`: runs the lateral-model check and writes its output folder."""

from __future__ import annotations

from pathlib import Path

from mjdrive.scenarios.config import ScenarioError, to_toml
from mjdrive.scenarios.outputs import RunOutputs, prepare_output_folder
from mjdrive.scenarios.run_folder import write_json
from mjdrive.scenarios.studies.model_check import run_model_check
from mjdrive.scenarios.studies.model_check_figure import write_figure


def run_model_check_scenario(scenario: dict, folder: Path, *, quick: bool = False):
    """`mjdrive run model-check`: writes run.toml, metrics.json, model_check.md and report.png
    into `folder`; uses the scenario's vehicle, seed and sensor noise scale."""
    if scenario.get("kind") != "model-check":
        raise ScenarioError(f"scenario '{scenario['name']}': 'kind' must be \"model-check\"")
    prepare_output_folder(folder)
    report = run_model_check(
        quick,
        vehicle=scenario["vehicle"]["name"],
        seed=scenario["seed"],
        noise_scale=scenario["sensors"]["noise_scale"],
    )
    metrics = report.metrics()
    table = report.table()
    (folder / "run.toml").write_text(to_toml(scenario))
    write_json(folder / "metrics.json", metrics)  # strict JSON: NaN as null
    (folder / "model_check.md").write_text(table + "\n")
    write_figure(report, folder / "report.png")
    summary = f"mjdrive run {scenario['name']}: completed\n{table}\n  outputs: {folder}/"
    return RunOutputs(folder=folder, metrics=metrics, completed=True, summary=summary)
