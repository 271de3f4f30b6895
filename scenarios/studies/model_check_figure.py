"""The `model-check` figure (as thesis Fig. 3.2-3.7): traces per speed and RMS errors per model."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from mjdrive.scenarios.studies.model_check import ModelCheckReport

DEG = 180.0 / math.pi
_STYLE = {
    "kinematic": dict(color="tab:orange", ls="--"),
    "dynamic": dict(color="tab:green", ls="-."),
    "dynamic_euler": dict(color="tab:purple", ls=":"),
    "steady_state": dict(color="tab:red", ls="-"),
}


def write_figure(report: ModelCheckReport, path: Path) -> None:
    """Rows: one per speed (slow-steer yaw rate, side slip, fast-steer yaw rate), then the RMS
    yaw-rate and side-slip errors per model and speed (log scale). Diverging model traces are
    cut at 1.5x the truth's range."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjdrive.scenarios.studies.model_check import MODELS

    speeds = report.speeds()
    fig, axes = plt.subplots(len(speeds) + 1, 3, figsize=(15, 3.0 * (len(speeds) + 1)))
    axes = np.atleast_2d(axes)
    panels = (("slow", 0, "yaw rate [deg/s]"), ("slow", 1, "side slip [deg]"))
    panels += (("fast", 0, "yaw rate [deg/s]"),)
    for row, v in enumerate(speeds):
        for col, (profile, signal, label) in enumerate(panels):
            ax = axes[row, col]
            case = next(
                (c for c in report.cases if c.speed_kph == v and c.profile == profile), None
            )
            if case is None:
                ax.set_visible(False)
                continue
            truth = (case.truth_yaw_radps, case.truth_sideslip_rad)[signal] * DEG
            ax.plot(case.time_s, truth, color="k", lw=2.0, label="plant (truth)")
            for model in MODELS:
                values = case.predicted[model][signal] * DEG
                mask = np.isfinite(values)
                ax.plot(case.time_s[mask], values[mask], lw=1.2, label=model, **_STYLE[model])
            span = 1.5 * max(float(np.max(np.abs(truth))), 1e-3)
            ax.set_ylim(-span, span)
            ax.set_title(f"{v:.0f} km/h, {profile} steer ({case.frequency_hz:g} Hz)", fontsize=9)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            if row == len(speeds) - 1:
                ax.set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=7, loc="upper right")
    metrics = report.metrics()
    width = 0.8 / len(MODELS)
    x = np.arange(len(speeds))
    for col, (key, label) in enumerate(
        (
            ("yaw_rate_rms_err_degps", "RMS yaw-rate error [deg/s]"),
            ("sideslip_rms_err_deg", "RMS side-slip error [deg]"),
        )
    ):
        ax = axes[-1, col]
        for i, model in enumerate(MODELS):
            values = [metrics[f"{key}_{model}_{v:.0f}kph"] for v in speeds]
            ax.bar(
                x + (i - (len(MODELS) - 1) / 2) * width,
                values,
                width,
                label=model,
                color=_STYLE[model]["color"],
            )
        ax.set_yscale("log")
        ax.set_xticks(x, [f"{v:.0f} km/h" for v in speeds])
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
    axes[-1, 0].legend(fontsize=7)
    ax = axes[-1, 2]
    ax.axis("off")
    p = report.pattern()
    ax.text(
        0.0,
        1.0,
        "\n".join(
            [
                f"kinematic fails at speed: {p.kinematic_fails_at_speed}",
                f"discrete dynamic fails at low speed: {p.dynamic_worse_at_low_speed}",
                f"steady state good everywhere: {p.steady_state_good_everywhere}",
                *p.notes,
            ]
        ),
        va="top",
        fontsize=8,
        family="monospace",
        wrap=True,
    )
    fig.suptitle("model-check: lateral models vs the MuJoCo plant (thesis Fig. 3.2-3.7)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
