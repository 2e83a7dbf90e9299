"""The study's outputs: per-epoch CSVs, the figures, ``report.md`` (E1-E6, ours beside the
paper's numbers) and ``summary.json`` (the same numbers, machine-readable).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import platform
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .comparison import comparison_section
from .figures import plot_e4, plot_nees, plot_rmse
from .paper import PAPER
from .runner import BatchResult, Study, SweepResult
from .statistics import fit_power_law, knee_dt, nees_interval

__all__ = ["Reporter", "write_csv"]

def write_csv(result: BatchResult, path: Path, interval_s: float) -> None:
    """Per-epoch statistics, one row every ``interval_s`` (and the last epoch)."""
    stride = max(1, round(interval_s / result.spec.dt_s))
    rows = np.arange(0, len(result.t_s), stride)
    if rows[-1] != len(result.t_s) - 1:
        rows = np.append(rows, len(result.t_s) - 1)
    names = ["t_s", *result.stats]
    table = np.column_stack([result.t_s[rows]] + [result.stats[k][rows] for k in result.stats])
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")


def _row(label: str, cells: Sequence[str]) -> str:
    return f"| {label} | " + " | ".join(cells) + " |"


def _fmt(value: float, digits: int = 4) -> str:
    if value is None or not math.isfinite(value):
        return "n/a"
    return f"{value:.{digits}g}"


class Reporter:
    """Writes CSVs, figures, ``report.md`` and ``summary.json`` of a study run into ``out``."""

    def __init__(self, study: Study, results: Mapping[str, Any], out: Path, command: str,
                 wall_s: float) -> None:
        self.study, self.results, self.out, self.command, self.wall_s = study, results, out, command, wall_s
        self.config = study.config
        self.summary: dict[str, Any] = {}
        self.lines: list[str] = []

    def write(self) -> str:
        self.out.mkdir(parents=True, exist_ok=True)
        c = self.config
        self.lines += [
            "# Study report", "",
            f"Command: `{self.command}`  ",
            f"Config: `{c.source}`; runs {c.runs}, duration {c.duration_s:g} s, seed {c.seed}, "
            f"dt {c.dt_s:g} s (E1-E3, E5, E6).  ",
            f"Machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
            f"numpy {np.__version__}; source {self.study.source_version or 'unknown'}.  ",
            f"Total wall time: {self.wall_s:.1f} s "
            f"({', '.join(f'{k} {v:.1f} s' for k, v in self.study.experiment_wall_s.items())}).", "",
            "Errors are truth - estimate; RMSE is over the runs of the 3-D error norm at each epoch; "
            "the shaded band of the figures is +-1 std over the runs of that norm, the dashed line "
            "the filter's own predicted RMS error sqrt(mean_runs trace P).", "",
        ]
        batches = {k: v for k, v in self.results.items() if isinstance(v, BatchResult)}
        for name, result in batches.items():
            write_csv(result, self.out / name / "stats.csv", c.csv_interval_s)
            plot_rmse([result], self.out / name / "rmse.png", result.spec.label, log=False,
                      power_law=self._power_law_tuple(name, result))
        self._section_e1_e3(batches)
        for name, value in self.results.items():
            kind = c.experiments[name]["kind"]
            if kind == "sampling_time":
                self._section_e4(name, value)
            elif kind == "consistency":
                self._section_e5(name, value)
            elif kind == "comparison":
                for (scenario, sensors, formulation), result in value.items():
                    write_csv(result, self.out / name / f"stats_{scenario}_{sensors}_{formulation}.csv",
                              c.csv_interval_s)
                lines, self.summary["e6"] = comparison_section(
                    name, value, self.out, c.experiments[name].get("pairs", []),
                    self.study.experiment_wall_s.get(name, 0.0))
                self.lines += lines
        text = "\n".join(self.lines) + "\n"
        (self.out / "report.md").write_text(text, encoding="utf-8")
        self.summary["wall_s"] = self.wall_s
        self.summary["experiment_wall_s"] = self.study.experiment_wall_s
        (self.out / "summary.json").write_text(json.dumps(self.summary, indent=2, default=float) + "\n",
                                               encoding="utf-8")
        return text

    def _power_law_tuple(self, name: str, result: BatchResult) -> tuple[float, float, float] | None:
        start = self.config.powerlaw_fit_start_s
        if result.spec.sensors != "ideal" or result.t_s[-1] <= start * 1.5:
            return None
        exponent, coefficient = fit_power_law(result.t_s, result.stats["pos_rmse_m"], start)
        return exponent, coefficient, start

    def _section_e1_e3(self, batches: Mapping[str, BatchResult]) -> None:
        if not batches:
            return
        c = self.config
        self.lines += ["## E1-E3: position RMSE against time", ""]
        order = [n for n in ("E1", "E2", "E3", "E3_uncalibrated") if n in batches] + \
                [n for n in batches if n not in ("E1", "E2", "E3", "E3_uncalibrated")]
        if len(order) > 1:
            plot_rmse([batches[n] for n in order], self.out / "rmse_e1_e2_e3.png",
                      "position RMSE: E1 ideal/16, E2 real/16, E3 real/28 (paper figs 1-2)", log=True)
            self.lines += ["![RMSE E1-E3](rmse_e1_e2_e3.png)", ""]
        times = sorted({t for t in (0.1 * c.duration_s, 0.3 * c.duration_s, c.duration_s)})
        self._e1_e3_table([batches[n] for n in order], times)
        if "E1" in batches:
            self._e1_power_law(batches["E1"])
        self._rmse_ratios(batches, times)
        if "E2" in batches and ("E3" in batches or "E3_uncalibrated" in batches):
            self._run_time_ratios(batches)
        self._sensor_error_states(batches)

    def _e1_e3_table(self, ordered: Sequence[BatchResult], times: Sequence[float]) -> None:
        """RMSE at ``times``, the filter's sigma, timings and notes, one row per batch."""
        header = "| experiment | " + " | ".join(f"RMSE at {t:g} s, m" for t in times) + \
                 " | filter sigma at end, m | filter loop, s | median step, ms | notes |"
        self.lines += [header, "|" + "---|" * (len(times) + 5)]
        for r in ordered:
            notes = []
            if r.status_counts:
                notes.append(", ".join(f"{k}: {v}" for k, v in r.status_counts.items()))
            if r.spec.sensors == "real":
                notes.append(f"{r.readings_at_range} readings at/over the +-range (saturation off)")
            if r.repairs:
                notes.append(f"{r.repairs} covariance repairs")
            self.lines.append(f"| {r.spec.label} | " + " | ".join(_fmt(r.value_at('pos_rmse_m', t))
                                                                for t in times)
                              + f" | {_fmt(r.final('pos_sigma_m'))} | {r.step_wall_s:.2f} | "
                              f"{1e3 * r.median_step_s:.3f} | {'; '.join(notes)} |")
            self.summary.setdefault("batches", {})[r.spec.name] = {
                "label": r.spec.label, "final_pos_rmse_m": r.final("pos_rmse_m"),
                "final_pos_rmse_se_m": r.final_pos_rmse_se_m(), "final_pos_sigma_m": r.final("pos_sigma_m"),
                "step_wall_s": r.step_wall_s, "median_step_s": r.median_step_s,
                "bookkeeping_wall_s": r.bookkeeping_wall_s, "readings_at_range": r.readings_at_range,
                "status_counts": r.status_counts}
        self.lines.append("")

    def _rmse_ratios(self, batches: Mapping[str, BatchResult], times: Sequence[float]) -> None:
        """Position RMSE of E2, E3, E3_uncalibrated over E1 (the paper's ratios) and of
        E3_uncalibrated over E2, at ``times``."""
        e1 = batches.get("E1")
        rows = []
        if e1 is not None:
            for name, paper in (("E2", PAPER["rmse_ratio_real16_to_ideal16"]),
                                ("E3", PAPER["rmse_ratio_real28_to_ideal16"]),
                                ("E3_uncalibrated", PAPER["rmse_ratio_real28_to_ideal16"])):
                if name in batches:
                    ratios = [batches[name].value_at("pos_rmse_m", t) / e1.value_at("pos_rmse_m", t)
                              for t in times]
                    rows.append(f"| {name} / E1 | " + " | ".join(_fmt(v, 3) for v in ratios)
                                + f" | {paper} |")
                    self.summary.setdefault("ratios", {})[f"{name}/E1"] = ratios[-1]
        if "E2" in batches and "E3_uncalibrated" in batches:
            e2, e3u = batches["E2"], batches["E3_uncalibrated"]
            ratios = [e3u.value_at("pos_rmse_m", t) / e2.value_at("pos_rmse_m", t) for t in times]
            rows.append("| E3_uncalibrated / E2 | " + " | ".join(_fmt(v, 3) for v in ratios) +
                        " | (observability check: about 1 expected) |")
            self.summary.setdefault("ratios", {})["E3_uncalibrated/E2"] = ratios[-1]
        if rows:
            self.lines += ["### Ratios of position RMSE", "",
                           "| ratio | " + " | ".join(f"at {t:g} s" for t in times) + " | paper |",
                           "|" + "---|" * (len(times) + 2), *rows, ""]

    def _run_time_ratios(self, batches: Mapping[str, BatchResult]) -> None:
        """Filter-loop time of the 28-state batches over E2's (same data, same run)."""
        self.lines += ["### Run time 28 / 16 states (same data, same run)", "",
                       "| pair | total filter loop | median per step | paper |", "|---|---|---|---|"]
        for name in ("E3", "E3_uncalibrated"):
            if name in batches:
                total = batches[name].step_wall_s / batches["E2"].step_wall_s
                median = batches[name].median_step_s / batches["E2"].median_step_s
                self.lines.append(f"| {name} / E2 | {total:.2f} | {median:.2f} | "
                                  f"{PAPER['time_ratio_28_to_16']} |")
                self.summary.setdefault("time_ratio_28_16", {})[name] = {"total": total,
                                                                         "median": median}
        self.lines.append("")

    def _sensor_error_states(self, batches: Mapping[str, BatchResult]) -> None:
        """The 28-state batches' bias errors and sigmas, first epoch -> last."""
        for name in ("E3", "E3_uncalibrated"):
            if name in batches:
                r = batches[name]
                s = r.stats
                self.lines.append(
                    f"{name} sensor-error states: accel bias error RMS "
                    f"{_fmt(s['accel_bias_err_rms_m_s2'][0])} "
                    f"-> {_fmt(r.final('accel_bias_err_rms_m_s2'))} m/s^2 (filter sigma "
                    f"{_fmt(s['accel_bias_sigma_m_s2'][0])} -> {_fmt(r.final('accel_bias_sigma_m_s2'))}); "
                    f"gyro bias error RMS {_fmt(s['gyro_bias_err_rms_deg_s'][0])} -> "
                    f"{_fmt(r.final('gyro_bias_err_rms_deg_s'))} deg/s (filter sigma "
                    f"{_fmt(s['gyro_bias_sigma_deg_s'][0])} -> {_fmt(r.final('gyro_bias_sigma_deg_s'))}).  ")
        self.lines.append("")

    def _e1_power_law(self, e1: BatchResult) -> None:
        start = self.config.powerlaw_fit_start_s
        t_end = float(e1.t_s[-1])
        if t_end <= 1.5 * start:
            return
        exponent, coefficient = fit_power_law(e1.t_s, e1.stats["pos_rmse_m"], start)
        edges = [start]
        while edges[-1] * 10.0 < t_end * 0.999:
            edges.append(edges[-1] * 10.0)
        edges.append(t_end)
        local = [(a, b, fit_power_law(e1.t_s, e1.stats["pos_rmse_m"], a, b)[0])
                 for a, b in itertools.pairwise(edges) if b > 1.5 * a]
        sigma_exponent = fit_power_law(e1.t_s, e1.stats["pos_sigma_m"], start)[0]
        self.lines += [
            "### E1 power law", "",
            f"Fit of log RMSE against log t over [{start:g}, {t_end:g}] s (log-spaced samples): "
            f"RMSE = {coefficient:.4g} t^**{exponent:.3f}** m "
            f"(paper: {PAPER['growth']}, exponent {PAPER['growth_exponent']}). "
            f"Local exponents: " + ", ".join(f"{a:g}-{b:g} s: {p:.2f}" for a, b, p in local)
            + f". The filter's own sigma grows with exponent {sigma_exponent:.3f}.", ""]
        self.summary["e1_power_law"] = {"exponent": exponent, "coefficient_m": coefficient,
                                        "local": [[a, b, p] for a, b, p in local],
                                        "sigma_exponent": sigma_exponent}

    def _section_e4(self, name: str, sweep: SweepResult) -> None:
        """E4: the paper's sampling-time table with ours beside it (the filter's own integrator),
        the same sweep with each other integrator, and the noise-free integration error's order."""
        own = next(iter(sweep.batches))
        by_dt = sweep.batches[own]
        dts = sorted(by_dt)
        rmse = [by_dt[d].final("pos_rmse_m") for d in dts]
        wall = [by_dt[d].step_wall_s for d in dts]
        tol = self.config.knee_tolerance
        ours_knee = knee_dt(dts, rmse, tol)
        paper_knee = knee_dt(PAPER["e4_dt_s"], PAPER["e4_rmse_m"], tol)
        lag, lag_along_f = self._euler_lag(dts, by_dt)
        for integrator, batches in sweep.batches.items():
            suffix = "" if integrator == own else f"_{integrator}"
            for d, result in batches.items():
                write_csv(result, self.out / name / f"stats_dt_{d:g}{suffix}.csv",
                          max(self.config.csv_interval_s, d))
        plot_e4(sweep, self.out / name / "e4_sampling_time.png")
        ref = dts.index(0.01) if 0.01 in dts else 0
        paper = dict(zip(PAPER["e4_dt_s"], zip(PAPER["e4_rmse_m"], PAPER["e4_time_s"], strict=True),
                         strict=True))
        p_rmse = [paper.get(d, (math.nan, math.nan))[0] for d in dts]
        p_time = [paper.get(d, (math.nan, math.nan))[1] for d in dts]
        own_rows = self._e4_batch_rows(own, by_dt, dts)
        rows = [_row("dt, s", [f"{d:g}" for d in dts]), "|---|" + "---|" * len(dts),
                _row("paper: position RMSE, m", [_fmt(v, 6) for v in p_rmse]), *own_rows[:2],
                _row(f"ours, {own}: Euler position lag a T dt / 2, m", [_fmt(v, 3) for v in lag]),
                _row(f"ours, {own}: Euler lag along f, m", [_fmt(v, 3) for v in lag_along_f]),
                _row("paper: RMSE / RMSE(0.01)", [_fmt(v / paper[0.01][0], 4) for v in p_rmse]),
                _row(f"ours, {own}: RMSE / RMSE(0.01)", [_fmt(v / rmse[ref], 4) for v in rmse]),
                _row("paper: run time, s", [_fmt(v, 6) for v in p_time]),
                own_rows[2],
                _row("paper: time / time(0.01)", [_fmt(v / paper[0.01][1], 3) for v in p_time]),
                _row(f"ours, {own}: time / time(0.01)", [_fmt(v / wall[ref], 3) for v in wall])]
        for integrator, batches in list(sweep.batches.items())[1:]:
            rows += self._e4_batch_rows(integrator, batches, dts)
        rows += self._e4_noise_free_rows(sweep, dts)
        runs, t_end = by_dt[dts[0]].runs, by_dt[dts[0]].t_s[-1]
        self.lines += [f"## {name}: sampling time (16 states, ideal sensors; {own} integrator, "
                       f"{', '.join(list(sweep.batches)[1:]) or 'no other'} beside it)", "",
                       f"Statistic: RMSE over the {runs} runs of the 3-D position error at the last epoch "
                       f"(t = {t_end:g} s), +- its standard error (delta method). Different dt use different "
                       "noise samples (direct path at 1/dt), so differences below about two standard errors "
                       "are not resolved. Mean error along f: the end-of-run error along the specific force, "
                       "where attitude errors cannot reach, so a deterministic integration error shows. "
                       "Wall time: the filter loop of the whole batch (all runs at once); '-': not run. "
                       "Noise-free: the integration alone from the true start with exact readings (no "
                       f"filter, no noise), its end position error over {self.config.duration_s:g} s; order: "
                       "log2 of the error at dt over the error at dt / 2, 1 for a first-order scheme, 2 for "
                       f"a second-order one (computed in {sweep.noise_free_wall_s:.1f} s).", "", *rows, "",
                       f"Knee rule ({own} integrator): the largest dt such that every dt up to it keeps the "
                       f"RMSE within {100 * tol:g} % of the RMSE at the smallest dt. Paper's row: "
                       f"**{paper_knee:g} s**; ours: **{ours_knee:g} s**.", "",
                       f"![E4]({name}/e4_sampling_time.png)", ""]
        self.summary["e4"] = {"dt_s": dts, "knee_dt_s": ours_knee, "paper_knee_dt_s": paper_knee,
                              "euler_lag_m": lag, "euler_lag_along_f_m": lag_along_f,
                              "integrators": {i: self._e4_summary(b) for i, b in sweep.batches.items()},
                              "noise_free_dt_s": sweep.noise_free_dt_s, "noise_free_m": sweep.noise_free_m,
                              "noise_free_wall_s": sweep.noise_free_wall_s}

    @staticmethod
    def _e4_batch_rows(integrator: str, batches: Mapping[float, BatchResult],
                       dts: Sequence[float]) -> list[str]:
        """RMSE at the end, mean error along f and wall time of one integrator's sweep ('-' where
        it did not run)."""
        def cells(text: Callable[[BatchResult], str]) -> list[str]:
            return [text(batches[d]) if d in batches else "-" for d in dts]

        return [_row(f"ours, {integrator}: position RMSE at end, m",
                     cells(lambda r: f"{r.final('pos_rmse_m'):.4g} +- {r.final_pos_rmse_se_m():.2g}")),
                _row(f"ours, {integrator}: mean error along f at end, m",
                     cells(lambda r: "{:.3g} +- {:.2g}".format(*r.mean_error_along_f()))),
                _row(f"ours, {integrator}: filter loop wall time, s",
                     cells(lambda r: f"{r.step_wall_s:.2f}"))]

    @staticmethod
    def _e4_noise_free_rows(sweep: SweepResult, dts: Sequence[float]) -> list[str]:
        """The noise-free integration error of every integrator on every scenario in the columns
        ``dts`` ('-' where not computed), and its order from halving dt, ``log2(e(dt) / e(dt/2))``
        where ``dt/2`` was computed too (1: first order, 2: second)."""
        rows = []
        for scenario, by_integrator in sweep.noise_free_m.items():
            for integrator, errors in by_integrator.items():
                error = dict(zip(sweep.noise_free_dt_s, errors, strict=True))
                halves = {d: next((e for h, e in error.items() if math.isclose(2.0 * h, d)), None)
                          for d in error}
                # n/a where an error is zero (no motion yet: nothing to integrate wrongly).
                order = {d: _fmt(math.log2(error[d] / half), 3) if error[d] > 0 < half else "n/a"
                         for d, half in halves.items() if half is not None}
                rows += [_row(f"noise-free, {scenario}, {integrator}: end position error, m",
                              [_fmt(error[d], 3) if d in error else "-" for d in dts]),
                         _row(f"noise-free, {scenario}, {integrator}: order (halving dt)",
                              [order.get(d, "-") for d in dts])]
        return rows

    @staticmethod
    def _e4_summary(batches: Mapping[float, BatchResult]) -> dict[str, list[float]]:
        dts = sorted(batches)
        along = [batches[d].mean_error_along_f() for d in dts]
        return {"dt_s": dts, "final_pos_rmse_m": [batches[d].final("pos_rmse_m") for d in dts],
                "final_pos_rmse_se_m": [batches[d].final_pos_rmse_se_m() for d in dts],
                "wall_s": [batches[d].step_wall_s for d in dts],
                "mean_error_along_f_m": [a for a, _ in along],
                "mean_error_along_f_se_m": [e for _, e in along]}

    def _euler_lag(self, dts: Sequence[float], by_dt: Mapping[float, BatchResult]) -> tuple[list[float], ...]:
        """E4's deterministic Euler position lag ``a T dt / 2`` (m) per dt of the study integrator
        on the paper's constant acceleration, and its component along the specific force."""
        accel = getattr(self.study.trajectory, "a_n", None)
        a = float(np.linalg.norm(accel)) if accel is not None else math.nan
        lag = [a * float(by_dt[d].t_s[-1]) * d / 2.0 for d in dts]
        c_en = getattr(self.study.trajectory, "c_en", None)
        lag_along_f = []
        for d, lag_d in zip(dts, lag, strict=True):
            f_e = by_dt[d].final_f_e_m_s2
            a_unit = (c_en @ accel) / a if c_en is not None and a > 0 else np.full(3, math.nan)
            lag_along_f.append(lag_d * float(a_unit @ f_e) / float(np.linalg.norm(f_e)))
        return lag, lag_along_f

    def _section_e5(self, name: str, results: Mapping[tuple[str, str], BatchResult]) -> None:
        runs = next(iter(results.values())).runs
        low, high = nees_interval(runs)
        (self.out / name).mkdir(parents=True, exist_ok=True)
        plot_nees(results, (low, high), self.out / name / "nees.png")
        for (ref, att), r in results.items():
            write_csv(r, self.out / name / f"stats_{ref}_{att}.csv", self.config.csv_interval_s)
        self.lines += [f"## {name}: consistency (average NEES over {runs} runs, 3 dof per block)", "",
                       f"95 % interval for a consistent filter: [{low:.3f}, {high:.3f}] (chi2(3N)/N). "
                       "Time average over all epochs, the fraction of epochs inside the interval, and the "
                       "value at the last epoch. Below the interval: the filter is pessimistic; above: it "
                       "is overconfident (its covariance cannot be trusted).", "",
                       "| experiment | attitude | pos: mean / inside / end | vel: mean / inside / end | "
                       "att: mean / inside / end |", "|---|---|---|---|---|"]
        rows = []
        table: dict[str, Any] = {}
        for (ref, att), r in results.items():
            cells = []
            for column in ("nees_pos", "nees_vel", "nees_att"):
                values = r.stats[column]
                inside = float(np.mean((values >= low) & (values <= high)))
                cells.append(f"{_fmt(float(np.mean(values)), 3)} / {100 * inside:.0f} % / "
                             f"{_fmt(float(values[-1]), 3)}")
                table.setdefault(f"{ref}/{att}", {})[column] = {"mean": float(np.mean(values)),
                                                                "inside": inside, "end": float(values[-1])}
            rows.append(f"| {ref} | {att} | " + " | ".join(cells) + " |")
        self.lines += [*rows, "", f"![NEES]({name}/nees.png)", ""]
        self.summary["e5"] = {"interval": [low, high], "table": table}
        csv_rows = ["experiment,attitude,block,mean_nees,fraction_inside,end_nees"]
        for key, blocks in table.items():
            ref, att = key.split("/")
            for block, v in blocks.items():
                csv_rows.append(f"{ref},{att},{block},{v['mean']:.9g},{v['inside']:.9g},{v['end']:.9g}")
        (self.out / name / "nees.csv").write_text("\n".join(csv_rows) + "\n", encoding="utf-8")
