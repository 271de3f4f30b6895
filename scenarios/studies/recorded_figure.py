"""Where the front-vehicle predictors win and lose on the recorded platoon (docs/car-following.md
§6): the 2 s speed error per regime and a figure of the errors over the trace.

Regimes of a prediction made at time t (trace time from the start of the replay):
stop-and-go (f slower than `SLOW_MPS`: the start from standstill and the final stop), warm-up
(t < `WARMUP_S` otherwise: the factors' convergence) and steady following (the rest).

`python -m mjdrive.scenarios.studies.recorded_figure [out.png]` runs the whole-trace study and
writes the figure (default docs/figures/recorded_prediction.png) and prints the regime table.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from mjdrive.estimation.lead_scoring import SHORT, PairScore
from mjdrive.estimation.lead_ukf_config import adaptive_config
from mjdrive.scenarios.studies.recorded_offline import (
    ACC_NOTE,
    REPO,
    VARIANTS,
    RecordedStudy,
    format_table,
    run_study,
)

WARMUP_S = 120.0
SLOW_MPS = 8.0
HORIZON_S = 2.0
REGIMES = ("warm-up", "stop-and-go", "steady")
# (variant, method) shown: CA and IDM on the adaptive filter's state, Steps A-D on both filters
SHOWN = (
    ("adaptive", "constant_acceleration"),
    ("as printed", "car_following"),
    ("adaptive", "car_following"),
    ("adaptive", "idm"),
)
ABLATION = {
    "adaptive, tau_h fixed": dataclasses.replace(adaptive_config(), estimate_time_headway=False)
}


def _name(variant: str, method: str) -> str:
    return f"{SHORT[method]} ({variant})"


def regimes(score: PairScore, method: str) -> np.ndarray:
    """Regime name of each `method` prediction at the 2 s horizon."""
    t = score.time_s[method][HORIZON_S]
    ctx_t, v = score.context["time_s"], score.context["v_f_mps"]
    speed = np.interp(t, ctx_t, v)
    return np.where(speed < SLOW_MPS, REGIMES[1], np.where(t < WARMUP_S, REGIMES[0], REGIMES[2]))


def regime_table(studies: dict[str, RecordedStudy]) -> list[str]:
    """2 s speed MAE per regime, every pair, for every (variant, method) of `SHOWN`."""
    lines = [f"2 s speed MAE [m/s] by regime ({ACC_NOTE})"]
    first = studies["adaptive"]
    for k, score in enumerate(first.pairs):
        base = regimes(score, "constant_acceleration")
        for r in REGIMES:
            mask = base == r
            if not mask.any():
                continue
            cells = " ".join(
                f"{_name(v, m)} "
                f"{np.mean(np.abs(studies[v].pairs[k].speed[m][HORIZON_S][mask])):.3f}"
                for v, m in SHOWN
                if v in studies
            )
            lines.append(f"{score.label:>12} {r:>11} n={int(mask.sum()):5d} {cells}")
    return lines


def _rolling(t: np.ndarray, err: np.ndarray, window_s: float = 30.0) -> np.ndarray:
    n = max(1, int(round(window_s / float(np.median(np.diff(t))))))
    kernel = np.ones(n) / n
    return np.convolve(np.abs(err), kernel, mode="same")


def write_figure(studies: dict[str, RecordedStudy], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pairs = studies["adaptive"].pairs
    fig, axes = plt.subplots(len(pairs), 1, figsize=(10, 2.2 * len(pairs)), sharex=True)
    axes = np.atleast_1d(axes)
    for k, ax in enumerate(axes):
        for v, m in (shown for shown in SHOWN if shown[0] in studies):
            score = studies[v].pairs[k]
            t = score.time_s[m][HORIZON_S]
            ax.plot(t, _rolling(t, score.speed[m][HORIZON_S]), lw=1.0, label=_name(v, m))
        score = pairs[k]
        twin = ax.twinx()
        twin.plot(score.context["time_s"], score.context["v_f_mps"], color="0.7", lw=0.8)
        twin.set_ylabel("v_f [m/s]", color="0.5")
        ax.axvspan(0.0, WARMUP_S, color="orange", alpha=0.12)
        ax.set_ylabel("2 s |err| [m/s]")
        ax.set_title(f"{score.label} (30 s moving mean; grey: speed of f)", fontsize=9)
    axes[0].legend(loc="upper right", fontsize=7, ncol=4)
    axes[-1].set_xlabel(f"time [s] ({ACC_NOTE}; shaded: warm-up)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else REPO / "docs" / "figures" / "recorded_prediction.png"
    studies = run_study(variants={**VARIANTS, **ABLATION})
    print("\n".join(regime_table(studies)))
    for name, study in studies.items():
        print(format_table(study, name))
    print("figure:", write_figure(studies, out))


if __name__ == "__main__":
    main()
