"""The study's figures: position RMSE against time (E1-E3), the sampling-time sweep beside the
paper's with the noise-free integration error (E4), the average NEES against its interval (E5),
the formulations' RMSE and NEES per data set (E6). PNG, 120 dpi; matplotlib is imported
only when a figure is drawn.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .paper import PAPER
from .runner import BatchResult, SweepResult

__all__ = ["plot_comparison", "plot_e4", "plot_nees", "plot_rmse"]

_COLOURS = {"E1": "tab:blue", "E2": "tab:red", "E3": "tab:green", "E3_uncalibrated": "tab:purple"}
_FORMULATION_COLOURS = {"input_15": "tab:cyan", "input_21": "tab:blue", "measurement_16": "tab:orange",
                        "measurement_28": "tab:red"}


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


def plot_e4(sweep: SweepResult, path: Path) -> None:
    """E4: end-of-run RMSE relative to the filter's integrator at dt = 0.01 s beside the paper's,
    the filter-loop time beside the paper's, and the noise-free integration error against dt."""
    fig, axes = _figure(15.0, 4.2, 1, 3)
    own = next(iter(sweep.batches))
    by_dt = sweep.batches[own]
    reference = by_dt[0.01 if 0.01 in by_dt else min(by_dt)].final("pos_rmse_m")
    for (integrator, batches), marker in zip(sweep.batches.items(), "o^v", strict=False):
        dts = sorted(batches)
        rmse = np.array([batches[d].final("pos_rmse_m") for d in dts])
        se = np.array([batches[d].final_pos_rmse_se_m() for d in dts])
        axes[0, 0].errorbar(dts, rmse / reference, yerr=se / reference, marker=marker, capsize=3,
                            label=f"ours, {integrator}")
        axes[0, 1].loglog(dts, [batches[d].step_wall_s for d in dts], f"{marker}-",
                          label=f"ours, {integrator} (filter loop, whole batch)")
    paper_ref = PAPER["e4_rmse_m"][PAPER["e4_dt_s"].index(0.01)]
    axes[0, 0].plot(PAPER["e4_dt_s"], np.asarray(PAPER["e4_rmse_m"]) / paper_ref, "s--", label="paper")
    axes[0, 0].set_xscale("log")
    axes[0, 0].set_ylabel(f"end-of-run position RMSE / ours ({own}) at dt = 0.01 s")
    axes[0, 1].loglog(PAPER["e4_dt_s"], PAPER["e4_time_s"], "s--", label="paper (Matlab)")
    axes[0, 1].set_ylabel("wall time, s")
    ax = axes[0, 2]
    for (scenario, by_integrator), colour in zip(sweep.noise_free_m.items(), ("tab:blue", "tab:red"),
                                                 strict=False):
        for (integrator, errors), style in zip(by_integrator.items(), ("o-", "^--", "v:"), strict=False):
            ax.loglog(sweep.noise_free_dt_s, errors, style, color=colour, label=f"{scenario}, {integrator}")
    ax.set_ylabel("noise-free end position error, m")
    ax.set_title("integration alone (exact readings): slope 1 first order, 2 second", fontsize=9)
    for ax in axes[0]:
        ax.set_xlabel("dt, s")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.savefig(path, dpi=120)


def plot_comparison(results: Mapping[tuple[str, str, str], BatchResult], interval: tuple[float, float],
                    path: Path) -> None:
    """E6: per data set (scenario and sensors, one column each) the position RMSE of every
    formulation against time, dashed its own predicted RMS error (top), and its average position
    NEES against the 95 % interval (bottom)."""
    cases = list(dict.fromkeys((scenario, sensors) for scenario, sensors, _ in results))
    fig, axes = _figure(4.0 * len(cases), 7.0, 2, len(cases))
    for column, case in enumerate(cases):
        top, bottom = axes[0, column], axes[1, column]
        for (scenario, sensors, formulation), result in results.items():
            if (scenario, sensors) != case:
                continue
            colour = _FORMULATION_COLOURS.get(formulation, "tab:grey")
            # Wide and pale for the measurement formulation: where both agree, both stay visible.
            width, alpha = (3.5, 0.5) if result.spec.imu_role == "measurement" else (1.2, 1.0)
            top.plot(result.t_s, result.stats["pos_rmse_m"], color=colour, lw=width, alpha=alpha,
                     label=formulation)
            top.plot(result.t_s, result.stats["pos_sigma_m"], color=colour, lw=1, ls="--")
            bottom.plot(result.t_s, result.stats["nees_pos"], color=colour, lw=width, alpha=alpha,
                        label=formulation)
        top.set_title(f"{case[0]}, {case[1]} sensors", fontsize=10)
        top.set_ylabel("position RMSE (dashed: filter's sigma), m")
        bottom.axhspan(*interval, color="grey", alpha=0.3, label="95 % interval")
        bottom.set_ylabel("average NEES, position (3 dof)")
        for ax in (top, bottom):
            ax.set_yscale("log")
            ax.set_xlabel("time, s")
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].legend(fontsize=7)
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
