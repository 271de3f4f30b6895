"""`report.png`: a multi-panel matplotlib figure of a run, in the spirit of the thesis's figures
(lane offset and heading error, steering, speed, then every estimate over its truth). A run
that follows a front vehicle gets the ch. 5 panels instead (Figs. 5.9-5.13): speeds, gap against
the desired gap, commanded and actual acceleration, fuel rate, gear and engine speed."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mjdrive.scenarios.trace import Trace  # noqa: E402

_BASE_PANELS = (
    ("lateral offset [m]", ("truth/lateral_offset_m", "control/target_offset_m")),
    ("heading error [deg]", ("truth/heading_error_deg",)),
    ("steering wheel [deg]", ("sensors/steering_wheel_deg", "commands/steering_wheel_deg")),
    ("speed [km/h]", ("truth/speed_kph",)),
    ("lateral accel. [m/s²]", ("truth/ay_mps2", "sensors/ay_mps2")),
    ("road grade / bank [deg]", ("truth/grade_deg", "truth/bank_deg")),
)

_FOLLOWING_PANELS = (
    ("speed [km/h]", ("truth/speed_kph", "traffic/front_speed_mps")),
    ("gap [m]", ("traffic/front_gap_m", "control/acc_desired_gap_m")),
    ("acceleration [m/s²]", ("commands/acceleration_mps2", "truth/ax_mps2")),
    ("fuel rate [g/s]", ("truth/fuel_rate_gps",)),
    ("gear", ("truth/gear", "control/acc_gear_request")),
    ("engine speed [rpm]", ("truth/engine_speed_rpm",)),
    ("lateral offset [m]", ("truth/lateral_offset_m", "control/target_offset_m")),
    ("time gap [s]", ("traffic/time_gap_s",)),
)
_SCALE = {"traffic/front_speed_mps": 3.6}  # plotted in the panel's unit (km/h)
_HEADLINE = (
    "offset_mean_m", "offset_std_m", "grade_err_std_deg", "bankroll_err_std_deg", "fuel_g",
    "gap_err_rms_m",
)  # fmt: skip

_PAIR_LABELS = {
    "grade_deg": "road grade [deg]",
    "bank_deg": "road bank [deg]",
    "roll_deg": "body roll [deg]",
    "bank_plus_roll_deg": "bank + roll [deg]",
    "vy_mps": "lateral speed [m/s]",
    "sideslip_deg": "side-slip [deg]",
}


def write_report(path: Path, *, trace: Trace, title: str, metrics: dict[str, float]) -> None:
    time = trace.time_s
    following = "traffic/front_gap_m" in trace and "control/acc_desired_gap_m" in trace
    base = _FOLLOWING_PANELS if following else _BASE_PANELS
    panels = [(label, [n for n in names if n in trace]) for label, names in base]
    pairs = [
        (label, [f"pairs/{name}/truth", f"pairs/{name}/estimate"])
        for name, label in _PAIR_LABELS.items()
        if f"pairs/{name}/estimate" in trace
    ]
    if pairs and not following:
        panels = [p for p in panels if not p[0].startswith("road grade")] + pairs
    panels = [p for p in panels if p[1]]
    rows = (len(panels) + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(13, 2.4 * rows + 0.8), sharex=True, squeeze=False)
    for ax, (label, names) in zip(axes.flat, panels, strict=False):
        for name in names:
            values = trace.column(name) * _SCALE.get(name, 1.0)
            style = "--" if name.endswith("/estimate") or name.startswith("commands") else "-"
            ax.plot(time, values, style, lw=1.1, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")  # "best" scans every data point: ~1 s a run
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    headline = ", ".join(f"{k} {v:.3g}" for k, v in metrics.items() if k in _HEADLINE)
    fig.suptitle(f"{title}   {headline}", fontsize=10)
    height = 2.4 * rows + 0.8
    # fixed margins: tight_layout draws the whole figure once more to measure it (~1 s a run)
    fig.subplots_adjust(
        left=0.07, right=0.985, bottom=0.55 / height, top=1.0 - 0.45 / height, wspace=0.2
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)
