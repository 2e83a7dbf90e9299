"""E6's outputs: the two formulations (the IMU as the mechanization's input, or as the filter's
measurement) side by side on each data set: accuracy, consistency and run time.

Per batch (one formulation on one scenario with one kind of sensors):

- accuracy: the position RMSE over the runs at the last epoch (m, with its standard error) and
  its RMS over time, ``sqrt(mean_epochs RMSE^2)`` (m; the epochs are equally spaced, so every
  second weighs the same);
- consistency: the time average of the average NEES per block (position, velocity, attitude;
  3 degrees of freedom each), as E5 reports it, against the same chi-square interval;
- run time: the median over chunks of the filter time per step (all runs at once), and the
  whole filter loop.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .figures import plot_comparison
from .runner import BatchResult
from .statistics import nees_interval

__all__ = ["comparison_section", "comparison_summary"]

_NEES_BLOCKS = ("nees_pos", "nees_vel", "nees_att")


def comparison_summary(result: BatchResult) -> dict[str, Any]:
    """One batch's figures (the module docstring), SI units in the key names."""
    s = result.stats
    return {"label": result.spec.label, "runs": result.runs, "final_pos_rmse_m": result.final("pos_rmse_m"),
            "final_pos_rmse_se_m": result.final_pos_rmse_se_m(),
            "rms_pos_rmse_m": float(np.sqrt(np.mean(s["pos_rmse_m"] ** 2))),
            "final_pos_sigma_m": result.final("pos_sigma_m"),
            "mean_nees": {block: float(np.mean(s[block])) for block in _NEES_BLOCKS},
            "median_step_s": result.median_step_s, "step_wall_s": result.step_wall_s,
            "status_counts": result.status_counts, "repairs": result.repairs}


def comparison_section(name: str, results: Mapping[tuple[str, str, str], BatchResult], out: Path,
                       pairs: Sequence[Sequence[str]], wall_s: float) -> tuple[list[str], dict[str, Any]]:
    """The report lines and summary of E6 (``results``: ``(scenario, sensors, formulation) ->
    batch``; ``pairs``: ``[input, measurement]`` formulations compared ratio by ratio; ``wall_s``
    the experiment's wall time); writes ``out/name/comparison.csv`` (the table) and
    ``e6_formulations.png``."""
    first = next(iter(results.values()))
    runs = first.runs
    low, high = nees_interval(runs)
    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    plot_comparison(results, (low, high), folder / "e6_formulations.png")
    lines = [f"## {name}: the IMU as input against the IMU as measurement", "",
             f"{runs} runs of {first.t_s[-1]:g} s at dt {first.spec.dt_s:g} s per data set; every filter "
             f"{first.spec.attitude}, integrator {first.spec.integrator}. A filter with sensor-error states "
             f"starts from the prior '{first.spec.sensor_error_prior}'. Final: the position RMSE at the last "
             "epoch +- its standard error; RMS: its RMS over time. NEES: the time average of the average "
             f"NEES over the runs (95 % interval for {runs} runs: [{low:.3f}, {high:.3f}]). Step: the median "
             f"filter time per step of the whole batch; loop: the whole filter loop. The experiment took "
             f"{wall_s:.0f} s.", "",
             "| data | formulation | final, m | RMS, m | filter sigma at end, m | NEES pos / vel / att | "
             "step, ms | loop, s | notes |", "|---|---|---|---|---|---|---|---|---|"]
    summary: dict[str, Any] = {}
    csv_rows = ["scenario,sensors,formulation,imu_role,states,final_pos_rmse_m,final_pos_rmse_se_m,"
                "rms_pos_rmse_m,final_pos_sigma_m,mean_nees_pos,mean_nees_vel,mean_nees_att,median_step_s,"
                "step_wall_s"]
    for (scenario, sensors, formulation), result in results.items():
        figures = comparison_summary(result)
        summary[f"{scenario}/{sensors}/{formulation}"] = figures
        nees = figures["mean_nees"]
        notes = [f"{k}: {v}" for k, v in result.status_counts.items()]
        if result.repairs:
            notes.append(f"{result.repairs} covariance repairs")
        spec = result.spec
        lines.append(f"| {scenario}, {sensors} | {formulation} ({spec.states} states, {spec.imu_role}) | "
                     f"{figures['final_pos_rmse_m']:.4g} +- {figures['final_pos_rmse_se_m']:.2g} | "
                     f"{figures['rms_pos_rmse_m']:.4g} | {figures['final_pos_sigma_m']:.4g} | "
                     + " / ".join(f"{nees[b]:.3g}" for b in _NEES_BLOCKS)
                     + f" | {1e3 * result.median_step_s:.3f} | {result.step_wall_s:.2f} | "
                     f"{'; '.join(notes)} |")
        csv_rows.append(",".join([scenario, sensors, formulation, spec.imu_role, str(spec.states)]
                                 + [f"{v:.9g}" for v in (
                                     figures["final_pos_rmse_m"], figures["final_pos_rmse_se_m"],
                                     figures["rms_pos_rmse_m"], figures["final_pos_sigma_m"],
                                     *(nees[b] for b in _NEES_BLOCKS), result.median_step_s,
                                     result.step_wall_s)]))
    (folder / "comparison.csv").write_text("\n".join(csv_rows) + "\n", encoding="utf-8")
    ratio_lines, ratios = _pair_ratios(results, pairs)
    lines += ["", *ratio_lines, f"![E6]({name}/e6_formulations.png)", ""]
    return lines, {"interval": [low, high], "batches": summary, "pair_ratios": ratios}


def _pair_ratios(results: Mapping[tuple[str, str, str], BatchResult],
                 pairs: Sequence[Sequence[str]]) -> tuple[list[str], dict[str, Any]]:
    """Per data set and pair ``(a, b)``: ``a``'s final position RMSE, RMS position error and median
    step time over ``b``'s (below 1: ``a`` is more accurate, or faster)."""
    if not pairs:
        return [], {}
    lines = ["Ratios, one formulation over the other on the same data (same runs, same initial errors):", "",
             "| data | pair | final RMSE | RMS | step time |", "|---|---|---|---|---|"]
    ratios: dict[str, Any] = {}
    for scenario, sensors in dict.fromkeys((k[0], k[1]) for k in results):
        for a, b in pairs:
            ra, rb = results[scenario, sensors, a], results[scenario, sensors, b]
            fa, fb = comparison_summary(ra), comparison_summary(rb)
            values = (fa["final_pos_rmse_m"] / fb["final_pos_rmse_m"],
                      fa["rms_pos_rmse_m"] / fb["rms_pos_rmse_m"], ra.median_step_s / rb.median_step_s)
            ratios[f"{scenario}/{sensors}/{a}/{b}"] = dict(zip(("final", "rms", "step"), values, strict=True))
            lines.append(f"| {scenario}, {sensors} | {a} / {b} | " + " | ".join(f"{v:.3g}" for v in values)
                         + " |")
    return [*lines, ""], ratios
