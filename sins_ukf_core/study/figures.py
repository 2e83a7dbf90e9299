"""The study's figures: position RMSE against time (E1-E3), the sampling-time sweep beside the
paper's (E4), the average NEES against its interval (E5). PNG, 120 dpi; matplotlib is imported
only when a figure is drawn.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .paper import PAPER
from .runner import BatchResult

__all__ = ["plot_e4", "plot_nees", "plot_rmse"]

_COLOURS = {"E1": "tab:blue", "E2": "tab:red", "E3": "tab:green", "E3_uncalibrated": "tab:purple"}


def _figure(width: float = 7.0, height: float = 4.5, rows: int = 1, cols: int = 1) -> tuple[Any, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.subplots(rows, cols, squeeze=False)


def plot_rmse(results: Sequence[BatchResult], path: Path, title: str, log: bool,
              power_law: tuple[float, float, float] | None = None) -> None:
    """Position RMSE against time, shaded +-1 sigma (std over runs of |dr|), dashed the filter's
    own predicted RMS error."""
    fig, axes = _figure()
    ax = axes[0, 0]
    for result in results:
        t, s = result.t_s, result.stats
        colour = _COLOURS.get(result.spec.name, "tab:orange")
        label = f"{result.spec.name} ({result.spec.states} states, {result.spec.sensors})"
        style = ":" if result.spec.name == "E3_uncalibrated" else "-"
        if result.spec.name == "E3_uncalibrated":
            label += ", on top of E2"
        ax.plot(t, s["pos_rmse_m"], color=colour, ls=style, lw=2 if style == ":" else 1.5, label=label)
        low = np.maximum(s["pos_rmse_m"] - s["pos_err_std_m"], 1e-3 if log else 0.0)
        ax.fill_between(t, low, s["pos_rmse_m"] + s["pos_err_std_m"], color=colour, alpha=0.2, lw=0)
        ax.plot(t, s["pos_sigma_m"], color=colour, ls="--", lw=1)
    if power_law is not None:
        exponent, coefficient, t_start = power_law
        tt = np.geomspace(t_start, results[0].t_s[-1], 50)
        ax.plot(tt, coefficient * tt**exponent, "k:", label=f"fit {coefficient:.3g} t^{exponent:.2f}")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("time, s")
    ax.set_ylabel("position RMSE, m")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.plot([], [], "k--", lw=1, label="filter's predicted RMS (sqrt mean tr P)")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)


def plot_e4(dts: Sequence[float], ours_rmse: Sequence[float], ours_se: Sequence[float],
            ours_time: Sequence[float], path: Path) -> None:
    fig, axes = _figure(10.0, 4.2, 1, 2)
    ref = list(dts).index(0.01) if 0.01 in dts else 0
    ax = axes[0, 0]
    ax.errorbar(dts, np.asarray(ours_rmse) / ours_rmse[ref], yerr=np.asarray(ours_se) / ours_rmse[ref],
                marker="o", label="ours", capsize=3)
    paper_ref = PAPER["e4_rmse_m"][PAPER["e4_dt_s"].index(0.01)]
    ax.plot(PAPER["e4_dt_s"], np.asarray(PAPER["e4_rmse_m"]) / paper_ref, "s--", label="paper")
    ax.set_xscale("log")
    ax.set_xlabel("dt, s")
    ax.set_ylabel("end-of-run position RMSE / RMSE at dt = 0.01 s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    ax.loglog(dts, ours_time, "o-", label="ours (filter loop, whole batch)")
    ax.loglog(PAPER["e4_dt_s"], PAPER["e4_time_s"], "s--", label="paper (Matlab)")
    ax.set_xlabel("dt, s")
    ax.set_ylabel("wall time, s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)


def plot_nees(results: Mapping[tuple[str, str], BatchResult], interval: tuple[float, float],
              path: Path) -> None:
    fig, axes = _figure(12.0, 4.2, 1, 3)
    for ax, (column, title) in zip(axes[0], (("nees_pos", "position"), ("nees_vel", "velocity"),
                                             ("nees_att", "attitude")), strict=True):
        for (name, att), result in results.items():
            ax.plot(result.t_s, result.stats[column], lw=1, ls="-" if att == "additive" else "--",
                    color=_COLOURS.get(name, "tab:orange"), label=f"{name} {att}")
        ax.axhspan(*interval, color="grey", alpha=0.3, label="95 % interval")
        ax.set_yscale("log")
        ax.set_title(f"average NEES, {title} (3 dof)", fontsize=10)
        ax.set_xlabel("time, s")
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.savefig(path, dpi=120)
