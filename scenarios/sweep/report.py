"""`report.png` of a campaign: a histogram of each chosen metric, each metric against each
axis, and a failure map (every run over the first two axes, by status)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

STATUS_COLOURS = {"completed": "tab:green", "ended_early": "tab:orange", "failed": "tab:red"}
MAX_METRICS = 4


def _axis_values(table: pa.Table, key: str) -> tuple[np.ndarray, list[str] | None]:
    """Numbers to plot for an axis column, and tick labels for a categorical one."""
    values = table.column(key).to_pylist()
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return np.asarray(values, dtype=float), None
    categories = sorted({str(v) for v in values})
    return np.array([categories.index(str(v)) for v in values], dtype=float), categories


def _jitter(n: int, categorical: bool) -> np.ndarray:
    return np.random.default_rng(0).uniform(-0.15, 0.15, n) if categorical else np.zeros(n)


def write_sweep_report(
    path: Path, table: pa.Table, *, metrics: list[str], axis_keys: list[str], title: str
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = metrics[:MAX_METRICS]
    status = np.array(table.column("status").to_pylist())
    ok = status == "completed"
    n_cols = 1 + max(1, len(axis_keys))
    n_rows = len(metrics) + 1
    fig, grid = plt.subplots(
        n_rows, n_cols, figsize=(3.4 * n_cols, 2.6 * n_rows), squeeze=False, layout="constrained"
    )
    for row, name in enumerate(metrics):
        values = np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=float)
        good = ok & np.isfinite(values)
        ax = grid[row][0]
        ax.hist(values[good], bins=min(30, max(5, int(good.sum() ** 0.5) + 1)), color="tab:blue")
        ax.set_xlabel(name)
        ax.set_ylabel("runs")
        for col, key in enumerate(axis_keys, start=1):
            x, categories = _axis_values(table, key)
            ax = grid[row][col]
            ax.scatter(x[good] + _jitter(int(good.sum()), categories is not None), values[good],
                       s=8, alpha=0.7)  # fmt: skip
            if categories is not None:
                ax.set_xticks(range(len(categories)), categories, rotation=20, fontsize=7)
            ax.set_xlabel(key, fontsize=8)
            ax.set_ylabel(name, fontsize=8)
        for col in range(len(axis_keys) + 1, n_cols):
            grid[row][col].axis("off")
    _failure_map(grid[-1][0], table, axis_keys, status)
    for col in range(1, n_cols):
        grid[-1][col].axis("off")
    counts = ", ".join(f"{s}: {int((status == s).sum())}" for s in STATUS_COLOURS)
    fig.suptitle(f"{title} ({len(status)} runs; {counts})")
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _failure_map(ax, table: pa.Table, axis_keys: list[str], status: np.ndarray) -> None:
    """Every run over the first two axes (or the first axis against the run id), by status."""
    if axis_keys:
        x, xcat = _axis_values(table, axis_keys[0])
        xlabel = axis_keys[0]
    else:
        x, xcat, xlabel = np.asarray(table.column("run_id").to_pylist(), float), None, "run id"
    if len(axis_keys) > 1:
        y, ycat = _axis_values(table, axis_keys[1])
        ylabel = axis_keys[1]
    else:
        y, ycat, ylabel = np.asarray(table.column("run_id").to_pylist(), float), None, "run id"
    for name, colour in STATUS_COLOURS.items():
        mask = status == name
        if mask.any():
            ax.scatter(x[mask] + _jitter(int(mask.sum()), xcat is not None),
                       y[mask] + _jitter(int(mask.sum()), ycat is not None),
                       s=10, color=colour, label=f"{name} ({int(mask.sum())})")  # fmt: skip
    if xcat is not None:
        ax.set_xticks(range(len(xcat)), xcat, rotation=20, fontsize=7)
    if ycat is not None:
        ax.set_yticks(range(len(ycat)), ycat, fontsize=7)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_title("failure map", fontsize=9)
    ax.legend(fontsize=7)
