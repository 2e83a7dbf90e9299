"""E7, aided Monte Carlo: GNSS (and, for a ground vehicle, wheel speed and the non-holonomic
constraint) bound the drift that E1-E6 measure unaided, through outages of 10, 30 and 60 s.

    .venv/bin/python -m sins_ukf_core.study.aided --out docs/study/E7            # 50 runs, ~6 min
    .venv/bin/python -m sins_ukf_core.study.aided --runs 5 --duration 60 --out /tmp/e7
    .venv/bin/python -m sins_ukf_core.study.aided --out docs/study/E7 --workers 2   # or --scheduler ADDR

Data: the study's ADIS16354 (``params/study_paper.yaml``: profile, seed, real sensors at
``dt_s``), its runs started as E6 starts them (:func:`.initial.initial_state`, the calibrated
sensor-error prior, and E6's filter keys over ``study.filter``'s, so the bias random walks are the
study's, matched to the simulated in-run biases; with the manoeuvring random walks for the
measurement formulation: :func:`filter_keys`). Scenarios: the paper's uniform acceleration and
the manoeuvring flight with GNSS at 1 Hz (1.5 m horizontal, 3 m vertical, white), and a ground vehicle
(:class:`~sins_ukf_core.sim.trajectory_aided.GroundVehicle`) that adds wheel speed at 20 Hz (0.05 m/s)
and the non-holonomic constraint. Every scenario loses GNSS for 10, 30 and 60 s (``OUTAGES_S``).

Reported per scenario and filter (:data:`COLUMNS`): RMSE over runs and epochs of position (3-D and
horizontal), velocity and attitude; per outage, the median over runs of the largest horizontal
error inside it; the position NEES (mean over runs, averaged over epochs) and the share of epochs
whose NEES is inside its 95 % interval; and for the filters with sensor-error states, the share
of runs whose estimate of each kind is within 3 sigma of the simulated value at the end of the
first GNSS period (40 s, where they are observable) and at the end.

Each row (a scenario and a filter: one batch of ``runs`` filters) is one call of :func:`row`, in
the serial run as on a cluster (``--workers N``, ``--scheduler ADDR``: :func:`.distributed.run_tasks`,
the path of the study's batches), and depends only on the study's config and its arguments (the
readings, the starts and the GNSS and wheel noise from streams seeded by the study's seed), so a
cluster's table is the serial one but for ``wall_s``. E7 is not among ``sins-ukf-study``'s
experiments because its batch is not theirs: observations fused between the steps, statistics
sampled from the solutions at 10 Hz, a row of :data:`COLUMNS` rather than per-epoch statistics.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from collections.abc import Iterator
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..estimator import Estimator
from ..sim.aiding import GnssReceiver, WheelOdometer
from ..sim.imu import SimulatedImu
from ..sim.trajectories import trajectory_from_config
from ..sim.trajectory import Manoeuvring
from ..sim.trajectory_aided import GroundVehicle
from ..state import strapdown_layout
from .config import StudyConfig
from .runner import Study
from .statistics import attitude_error_b, nees_interval

OUTAGES_S = ((40.0, 50.0), (70.0, 100.0), (115.0, 175.0))
"""GNSS outages (start, end), s: 10, 30 and 60 s."""
CALIBRATION_CHECK_S = 40.0
"""The end of the first GNSS period: where the sensor errors have been observable longest before an outage."""
FORMULATIONS = {"input_15": {"imu_role": "input", "filter_states": 15},
                "input_21": {"imu_role": "input", "filter_states": 21},
                "measurement_16": {"imu_role": "measurement", "filter_states": 16},
                "measurement_28": {"imu_role": "measurement", "filter_states": 28}}
SCENARIOS = ("paper", "manoeuvring", "ground")
COLUMNS = ("scenario", "filter", "runs", "pos_rmse_m", "horizontal_rmse_m", "vel_rmse_m_s", "att_rmse_deg",
           "outage_10s_max_m", "outage_30s_max_m", "outage_60s_max_m", "nees_pos_mean", "nees_inside_share",
           "sensor_errors_within_3sigma_40s", "sensor_errors_within_3sigma_end", "wall_s")
_SAMPLE_EVERY = 10
"""Epochs between the statistics' samples (10 Hz at the study's dt)."""


@dataclass(frozen=True)
class Scenario:
    trajectory: object
    wheel: bool


def scenarios(study_config: StudyConfig, duration_s: float) -> dict[str, Scenario]:
    paper = dict(study_config.scenario_trajectory("paper")) | {"duration_s": duration_s}
    return {"paper": Scenario(trajectory_from_config(paper), False),
            "manoeuvring": Scenario(Manoeuvring(duration_s=max(duration_s, 1.0)), False),
            "ground": Scenario(GroundVehicle(duration_s=max(duration_s, 1.0)), True)}


def filter_keys(study_config: StudyConfig, formulation: str) -> dict[str, object]:
    """The filter keys of ``formulation``'s batches, as E6 resolves them
    (:meth:`.runner.Study.comparison_specs`): the formulation's over the manoeuvring scenario's
    over E6's over ``study.filter``. ``study.filter`` holds the sensor-error random walks that
    match the simulated in-run biases (first-order Gauss-Markov, ``std sqrt(2 / tau)``); without
    it the library's defaults (accelerometer 1e-4 m/s^2/sqrt(s), a tenth of the simulated 9.7e-4;
    gyro 1e-5 rad/s/sqrt(s) against 3.7e-5) make every aided filter overconfident."""
    c = study_config
    return (dict(c.filter) | dict(c.experiments["E6"].get("filter", {}))
            | dict(c.scenario_filter("manoeuvring")) | FORMULATIONS[formulation])


def run_scenario(study: Study, name: str, scenario: Scenario, formulation: str, runs: int,
                 duration_s: float) -> dict[str, object]:
    """One batch: ``runs`` filters of ``formulation`` through ``scenario``; the row of :data:`COLUMNS`."""
    c = study.config
    tic = time.perf_counter()
    dt = c.dt_s
    imu = SimulatedImu(c.profile, "real", c.seed)
    data = imu.generate_batch(scenario.trajectory, duration_s, runs, output_rate_hz=1.0 / dt)
    keys = filter_keys(c, formulation)
    spec = study._spec(f"E7 {name}/{formulation}", keys, "real", "calibrated", dt, runs, "paper")
    config = study.estimator_config(spec, imu).replace(history_s=0.0, nhc_enabled=scenario.wheel)
    traj = scenario.trajectory
    config = config.replace(initial_latitude_deg=traj.lat_deg, initial_longitude_deg=traj.lon_deg,
                            initial_height_m=traj.h_m)
    est = study._started_estimator(spec, data, config)
    observations = _observations(est, scenario, duration_s, runs, c.seed)
    layout = strapdown_layout(spec.states, spec.attitude)
    truth = data.truth
    n = len(data.t)
    accel = np.ascontiguousarray(np.swapaxes(data.accel_b, 0, 1))
    gyro = np.ascontiguousarray(np.swapaxes(data.gyro_b, 0, 1))
    samples = []
    o = 0
    for k in range(1, n):
        while o < len(observations) and observations[o].t <= data.t[k]:
            est.fuse(observations[o])
            o += 1
        est.step(data.t[k], accel[k], gyro[k])
        if k % _SAMPLE_EVERY == 0:
            samples.append((k, est.solution()))
    row = _statistics(est, data, truth, samples, layout, runs)
    row.update(scenario=name, filter=formulation, runs=runs, wall_s=round(time.perf_counter() - tic, 1))
    return row


def row(study: Study, name: str, formulation: str, runs: int, duration_s: float) -> dict[str, object]:
    """The row of scenario ``name`` and ``formulation``: :func:`run_scenario` on :func:`scenarios`'."""
    return run_scenario(study, name, scenarios(study.config, duration_s)[name], formulation, runs, duration_s)


def _row_on_worker(config: StudyConfig, name: str, formulation: str, runs: int,
                   duration_s: float) -> dict[str, object]:
    from .distributed import worker_study

    return row(worker_study(config), name, formulation, runs, duration_s)


def rows(study: Study, cells: list[tuple[str, str]], runs: int, duration_s: float,
         client: object | None = None) -> Iterator[dict[str, object]]:
    """The rows of ``cells`` (scenario, formulation), in their order: here one after another, or
    with ``client`` as tasks on its cluster (yielded in order as they finish)."""
    if client is None:
        for name, formulation in cells:
            yield row(study, name, formulation, runs, duration_s)
        return
    from .distributed import run_tasks

    done: dict[int, dict[str, object]] = {}
    arguments = [(study.config, name, formulation, runs, duration_s) for name, formulation in cells]
    given = 0
    for i, result in run_tasks(client, _row_on_worker, arguments, progress=False, desc="E7"):
        done[i] = result
        while given in done:
            yield done.pop(given)
            given += 1


def _observations(est: Estimator, scenario: Scenario, duration_s: float, runs: int, seed: int) -> list:
    fixes = GnssReceiver(outages_s=OUTAGES_S).fixes(scenario.trajectory, duration_s, seed=seed + 7, runs=runs)
    out = [est.aiding.fix(t, *np.moveaxis(fixes.lla[:, i], -1, 0), fixes.covariance_enu_m2[i])
           for i, t in enumerate(fixes.t)]
    if scenario.wheel:
        wheel = WheelOdometer(rate_hz=20.0).speeds(scenario.trajectory, duration_s, seed=seed + 8, runs=runs)
        out += [est.aiding.wheel_speed(t, wheel.speed_m_s[:, i], wheel.std_m_s)
                for i, t in enumerate(wheel.t)]
    return sorted(out, key=lambda obs: obs.t)


def _statistics(est: Estimator, data, truth, samples, layout, runs: int) -> dict[str, object]:
    t = np.array([sol.t for _, sol in samples])
    index = np.array([k for k, _ in samples])
    e_r = np.stack([sol.r_e for _, sol in samples]) - truth.r_e[index][:, None, :]
    e_n = e_r @ est.c_en
    e_v = np.stack([sol.v_e for _, sol in samples]) - truth.v_e[index][:, None, :]
    e_att = np.stack([attitude_error_b(sol.q_eb, truth.q_eb[k]) for k, sol in samples])
    horizontal = np.hypot(e_n[..., 0], e_n[..., 1])
    cov = np.stack([sol.cov_r_e for _, sol in samples])
    nees = np.einsum("tri,tri->tr", e_r, np.linalg.solve(cov, e_r[..., None])[..., 0]).mean(axis=1)
    low, high = nees_interval(runs, 3)
    row: dict[str, object] = {
        "pos_rmse_m": _rms(np.linalg.norm(e_r, axis=-1)), "horizontal_rmse_m": _rms(horizontal),
        "vel_rmse_m_s": _rms(np.linalg.norm(e_v, axis=-1)),
        "att_rmse_deg": round(math.degrees(float(np.sqrt(np.mean(np.sum(e_att**2, axis=-1))))), 3),
        "nees_pos_mean": round(float(nees.mean()), 2),
        "nees_inside_share": round(float(np.mean((nees >= low) & (nees <= high))), 3)}
    for (start, end), column in zip(OUTAGES_S, ("outage_10s_max_m", "outage_30s_max_m", "outage_60s_max_m"),
                                    strict=True):
        inside = (t >= start) & (t <= end)
        row[column] = round(float(np.median(horizontal[inside].max(axis=0))), 2) if inside.any() else ""
    for column, at in (("sensor_errors_within_3sigma_40s", CALIBRATION_CHECK_S),
                       ("sensor_errors_within_3sigma_end", t[-1])):
        row[column] = _sensor_errors_within(samples, data, t, at)
    return row


def _sensor_errors_within(samples, data, t: np.ndarray, at_s: float) -> str:
    """``kind share`` for each sensor-error kind the filter has: the share of (run, axis) whose
    estimate is within 3 sigma of the simulated value at the sample nearest ``at_s``."""
    i = int(np.argmin(np.abs(t - at_s)))
    k, sol = samples[i]
    if sol.sensor_errors is None:
        return ""
    state, error = sol._model.output_layout.state, sol._model.output_layout.error
    truth = {"b_a": data.accel_bias_b[:, k], "b_g": data.gyro_bias_b[:, k],
             "s_a": data.accel_scale, "s_g": data.gyro_scale}
    parts = []
    for name in ("s_a", "s_g", "b_a", "b_g"):
        if name not in state:
            continue
        estimate = sol.x[:, state[name]]
        sigma = np.sqrt(np.diagonal(sol.covariance, 0, -2, -1)[:, error[name]])
        parts.append(f"{name} {np.mean(np.abs(estimate - truth[name]) <= 3.0 * sigma):.2f}")
    return "; ".join(parts)


def _rms(values: np.ndarray) -> float:
    return round(float(np.sqrt(np.mean(np.square(values)))), 3)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="params/study_paper.yaml")
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--duration", type=float, default=180.0, help="s (the outages end at 175 s)")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument("--filters", default=",".join(FORMULATIONS))
    parser.add_argument("--scheduler", metavar="ADDRESS", help="the rows as tasks on this Dask scheduler")
    parser.add_argument("--workers", type=int, metavar="N", help="on an embedded cluster of N workers")
    args = parser.parse_args(argv)
    study = Study(StudyConfig.from_yaml(args.config), progress=False)
    args.out.mkdir(parents=True, exist_ok=True)
    cells = [(name, formulation) for name in args.scenarios.split(",")
             for formulation in args.filters.split(",")]
    table = []
    with _client(args.scheduler, args.workers) as client:
        for line in rows(study, cells, args.runs, args.duration, client):
            print(" ".join(f"{key}={line[key]}" for key in COLUMNS), file=sys.stderr, flush=True)
            table.append(line)
    with open(args.out / "aided.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(table)
    print(f"wrote {args.out / 'aided.csv'}")
    return 0


def _client(scheduler: str | None, workers: int | None) -> AbstractContextManager[object | None]:
    """A Dask client when asked for a cluster (Dask imported only then), else None."""
    if scheduler is None and workers is None:
        return nullcontext(None)
    from ..cluster import dask_client

    return dask_client(scheduler, workers)


if __name__ == "__main__":
    raise SystemExit(main())
