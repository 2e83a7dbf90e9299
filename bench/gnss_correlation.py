"""How correlated the car's u-blox fixes are, and what std inflation that implies, without the truth.

    .venv/bin/python bench/gnss_correlation.py [../shared/data/comma2k19_ex1]
        [--params params/car_comma2k19.yaml] [--large-std 20] [--window-s 10] [--anchor-s 5]
        [--detrend 1] [--sweep]

Why: ``params/car_comma2k19.yaml`` fuses the 10 Hz fixes (no accuracy field) with the receiver
class's 2 m / 4 m std scaled by sqrt(10) (6.3 m / 12.6 m), on the physical ground that the fixes
come out of the receiver's own navigation filter and are correlated over seconds, so that taken as
independent at 10 Hz they overstate their information. The factor was chosen after seeing the 3-sigma
share against the reference. This script checks it from the sensors alone: nothing here opens
``/ground_truth/*`` (the bag is read through ``process_bag``'s own ``inputs`` with the IMU and the
aiding topics only; the start state is the parameter file's, as in every run of that file).

What it measures, per setting of the fix std (``gnss_default_std_m``, every other parameter the
file's), the filter run as ``process_bag`` runs it (the same ``inputs``, ``EstimatorRunner`` and its
``process_input``, in this process), each fix's innovation ``nu`` (fix
minus the predicted antenna position, ENU at the fix, m) and its predicted covariance ``S``, taken
in the core's gate when the fix is first decided (``Gate.apply`` wrapped on the instance: the
decision is the core's own; a late fix is decided in its history replay, at its own stamp):

- ``receiver``: 2 / 2 / 4 m, the receiver class's; ``file``: the parameter file's value;
- ``large``: ``--large-std`` (default 20 m, ten times the receiver's) horizontally, twice that up:
  the fixes pull the dead reckoning only over tens of seconds, so ``nu`` is the fix error against
  the IMU + CAN speed + NHC dead reckoning rather than what a filter that follows the fixes leaves
  (an over-trusting filter absorbs every slow fix error into its state: its innovations show only
  the fix error's fast part, correlated because the filter lags it);
- ``dead reckoning``: windows of ``--window-s`` in which the fixes carry no information (1e4 m, the
  largest the parameter allows: 600 such fixes say less than 400 m), each after ``--anchor-s`` of
  fixes at the file's std (the first from the file's start state), so ``nu`` is the fix minus a
  dead reckoning started from an aided state (time offset and lever arm applied by the core). Each
  window's polynomial of order ``--detrend`` is removed (the dead reckoning's drift is slow: a
  heading or speed-scale error grows linearly), leaving the fix error at periods below the window
  plus the dead reckoning's short-term noise. Also printed: the dead reckoning's own predicted
  sigma at the windows' ends (``S - R``) and ``nu^2`` over it.

Figures, per axis (E, N, U, and along / across the track from the filter's own velocity):

- NIS: mean of ``nu^T S^-1 nu`` (3 if ``S`` is honest), and per axis ``nu_i^2 / S_ii`` (1 if honest);
- the innovations' autocorrelation at lags 0.1 s .. 10 s (the fixes on their 0.1 s grid, a missing
  epoch left out of the pairs; mean removed, or the windows' trend);
- the correlation time ``tau``: the first lag below 1/e, and a fit of a first-order Gauss-Markov
  error plus a white part, ``acf(k) = a exp(-k dt / tau)`` for k > 0, made on the *expected*
  autocorrelation of that model after the same mean or trend removal (a 10 s detrend makes a slow
  error's autocorrelation fall below 1/e within a second or two and go negative), over lags up to
  ``--fit-max-s``; ``>=100`` is the grid's end (no decay seen);
- the std inflation of treating such samples as independent: the variance of a mean of n samples
  of a first-order Markov error sampled every dt with ``rho = exp(-dt / tau)`` is about
  ``(1 + rho) / (1 - rho)`` times the white one's, so ``f_GM = sqrt((1 + rho) / (1 - rho))``;
  ``f_mix = sqrt((1 - a) + a (1 + rho) / (1 - rho))`` with the white part; and the model-free
  ``f_int = sqrt(1 + 2 sum acf(k))`` summed to the first lag at or below zero (biased low by the
  detrend, and by the whole-series mean for a slow error);
- the white-equivalent std, ``std x f_int``: the std a white error at 10 Hz would need to carry
  what the measured, correlated one carries over long spans (its long-run std). A constant error
  (a bias over the whole run) has no truth-free measure here: no setting can see it.

``--sweep`` also runs the fix std at fractions of the receiver's (the NIS and lag-0.1 s figures):
where the NIS mean would reach 3, were the 10 Hz innovations taken at face value.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sins_ukf_ros.bags.io import IMU_TYPE, BagError, InputBag
from sins_ukf_ros.bags.pipeline import AidingItem, fuse_aiding, inputs
from sins_ukf_ros.bags.process import aiding_topics
from sins_ukf_ros.bags.setup import NodeSetup, load_node_setup
from sins_ukf_ros.runner import EstimatorRunner

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"  # ../shared/data beside the repository
DT = 0.1
"""The fixes' period, s (META: 10 Hz; one 0.2 s gap)."""
LAGS_S = (0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0)
"""Lags printed."""
RECEIVER_STD = (2.0, 2.0, 4.0)
"""The u-blox class's per-axis std (m): the file's comment."""
NO_INFORMATION_STD = 1e4
"""The largest ``gnss_default_std_m`` the parameter allows: fixes that inform nothing."""
AXES = ("E", "N", "U", "along", "cross")
SUMMARY_AXES = ("along", "cross", "U")


@dataclass
class FixInnovations:
    """Each fix's innovation, as the gate first decided it."""

    t: np.ndarray         # (n,) the fix's stamp in the runner's seconds (time offset applied)
    nu: np.ndarray        # (n, 5) fix minus prediction: E, N, U, along, cross (m)
    s_diag: np.ndarray    # (n, 5) its predicted variance, R included (m^2)
    r_diag: np.ndarray    # (n, 5) the fix's own variance R (m^2)
    nis: np.ndarray       # (n,) nu^T S^-1 nu (3 dof)
    status: list[str]
    seconds: float        # the run's wall time


Schedule = Callable[[float], tuple[float, float, float]]
"""The fix std (E, N, U, m) for a fix stamped ``t`` (the runner's seconds)."""


def _rotated_diag(m: np.ndarray, u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``(n, 5)``: E, N, U diagonal of ``m`` ``(n, 3, 3)`` and its along (``u``) and across (``w``) terms."""
    h = m[:, :2, :2]
    return np.column_stack([np.diagonal(m, 0, 1, 2), np.einsum("ni,nij,nj->n", u, h, u),
                            np.einsum("ni,nij,nj->n", w, h, w)])


def run(bag_path: Path, setup: NodeSetup, std: tuple[float, float, float],
        schedule: Schedule | None = None, first_s: float = math.inf) -> FixInnovations:
    """The file's filter with the fix std ``std`` (or ``schedule(t)`` per fix) over the bag's first
    ``first_s`` seconds, as ``process_bag`` steps it (in this process), each fix's innovation
    recorded; the truth topics are not opened."""
    started = time.perf_counter()
    config = setup.config.replace(gnss_default_std_m=list(std))
    setup = NodeSetup(config, setup.options)
    runner = EstimatorRunner(config, setup.options, defer_output=True)
    estimator = runner.estimator
    gate, sensors = estimator.gate, estimator.aiding
    decide, make_fix = gate.apply, sensors.fix
    rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    status: list[str] = []

    def apply(filt, model, obs, x, p, counting):  # Gate.apply's signature
        first = counting and obs.sensor == "gnss_position"
        if first:
            nu = filt.innovate(x, p, obs.y, partial(obs.predict, model), obs.r)
            v_n = estimator.solution_of(obs.t, x, p).v_n
            rows.append((obs.t, np.array(nu.innovation, float), np.array(nu.s, float), np.array(obs.r, float),
                         v_n[:2].copy()))
        result = decide(filt, model, obs, x, p, counting)
        if first:
            status.append(gate.last_outcome.status)
        return result

    def fix(*args, **kwargs):  # AidingSensors.fix's signature; the std by the schedule
        obs = make_fix(*args, **kwargs)
        return obs if schedule is None else replace(obs, r=np.diag(np.square(schedule(obs.t))))

    gate.apply = apply  # on these instances only: the core's decisions are unchanged
    sensors.fix = fix
    with InputBag(bag_path) as bag:
        imu = bag.topic("/imu/data", (IMU_TYPE,))
        aiding, absent = aiding_topics(bag, setup, {})
        if "fix" not in aiding:
            raise BagError(f"{bag_path}: no fixes to fuse ({absent or 'use_fix is false'})")
        for item in inputs(bag, imu, aiding, setup):
            if (item.t_ns if isinstance(item, AidingItem) else item[0]) - bag.start_ns > first_s * 1e9:
                break
            if isinstance(item, AidingItem):
                fuse_aiding(runner, item)
            else:
                runner.process_reading(item[3])
    t, nu3, s3, r3, v = (np.array([row[i] for row in rows]) for i in range(5))
    u = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9)  # along-track unit (E, N)
    w = np.stack([-u[:, 1], u[:, 0]], axis=1)                        # across, to the left
    nu = np.column_stack([nu3, np.einsum("ij,ij->i", nu3[:, :2], u), np.einsum("ij,ij->i", nu3[:, :2], w)])
    nis = np.einsum("ni,ni->n", nu3, np.linalg.solve(s3, nu3[..., None])[..., 0])
    return FixInnovations(t, nu, _rotated_diag(s3, u, w), _rotated_diag(r3, u, w), nis, status,
                          time.perf_counter() - started)


# --- autocorrelation on the 0.1 s grid, per segment (the whole run, or windows) -----------------
@dataclass
class Segment:
    """One stretch of a series: its grid indices (int, increasing; gaps allowed), its values with the
    mean or trend removed, the trend's design ``h`` and pseudo-inverse, and the pairs at each lag."""

    k: np.ndarray
    x: np.ndarray
    h: np.ndarray
    h_pinv: np.ndarray
    pairs: list[tuple[np.ndarray, np.ndarray]]

    def residual_covariance(self, c: np.ndarray) -> np.ndarray:
        """``M C M^T`` with ``M = I - h h^+`` (what removing the trend does to a covariance ``C``),
        in O(n^2 p)."""
        hc = self.h_pinv @ c
        return c - self.h @ hc - (self.h @ hc).T + self.h @ (hc @ self.h_pinv.T) @ self.h.T


def segments(t: np.ndarray, x: np.ndarray, labels: np.ndarray, order: int, max_lag: int,
             min_samples: int = 20) -> list[Segment]:
    """``x`` (one axis) on the 0.1 s grid, one segment per label >= 0 (``labels`` per sample: the
    whole run, or windows), each's polynomial of ``order`` removed (0: its mean); pairs kept for
    lags 0..max_lag."""
    k = np.round((t - t[0]) / DT).astype(int)
    out = []
    for label in np.unique(labels[labels >= 0]):
        sel = labels == label
        if sel.sum() < min_samples:
            continue
        ks = k[sel]
        h = np.vander((ks - ks.mean()) / max(1.0, float(np.ptp(ks))), order + 1)
        h_pinv = np.linalg.pinv(h)
        pairs = []
        for lag in range(max_lag + 1):
            b = np.searchsorted(ks, ks + lag)
            ok = b < len(ks)
            ok[ok] = ks[b[ok]] == ks[ok] + lag
            pairs.append((np.nonzero(ok)[0], b[ok]))
        out.append(Segment(ks, x[sel] - h @ (h_pinv @ x[sel]), h, h_pinv, pairs))
    return out


def acf(segs: list[Segment], max_lag: int) -> np.ndarray:
    """Pooled autocorrelation at lags 0..max_lag (grid steps): mean lag product over all pairs of
    every segment, over the pooled variance; NaN where no pair."""
    var = sum(float(s.x @ s.x) for s in segs) / sum(len(s.x) for s in segs)
    out = np.full(max_lag + 1, np.nan)
    for lag in range(max_lag + 1):
        total, count = 0.0, 0
        for s in segs:
            a, b = s.pairs[lag]
            total += float(s.x[a] @ s.x[b])
            count += len(a)
        if count:
            out[lag] = total / count / var
    return out


def _expected_acf_terms(segs: list[Segment], tau_s: float, max_lag: int) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` per lag: the expected lag products of the residual of a unit-variance series
    ``a * GaussMarkov(tau) + (1 - a) * white``, which is ``a A + B`` (A from the Markov part less
    white, B from the white), summed over the pairs and divided by their number."""
    num_a, num_b, counts = np.zeros(max_lag + 1), np.zeros(max_lag + 1), np.zeros(max_lag + 1)
    for s in segs:
        lags = np.abs(s.k[:, None] - s.k[None, :]) * DT
        identity = np.eye(len(s.k))
        g_a = s.residual_covariance(np.exp(-lags / tau_s) - identity)
        g_b = s.residual_covariance(identity)
        for lag in range(max_lag + 1):
            a, b = s.pairs[lag]
            num_a[lag] += g_a[a, b].sum()
            num_b[lag] += g_b[a, b].sum()
            counts[lag] += len(a)
    counts = np.maximum(counts, 1)
    return num_a / counts, num_b / counts


def fit_markov(segs: list[Segment], measured: np.ndarray, fit_lags: int) -> tuple[float, float]:
    """``(tau s, a)`` of the Gauss-Markov-plus-white model whose expected autocorrelation, after the
    same mean or trend removal, best matches ``measured`` at lags 1..fit_lags (least squares; a grid
    of tau from 0.03 to 100 s and a from 0 to 1)."""
    target = measured[1:fit_lags + 1]
    keep = np.isfinite(target)
    shares = np.linspace(0.0, 1.0, 101)
    best = (math.inf, math.nan, math.nan)
    for tau in np.geomspace(0.03, 100.0, 90):
        big_a, big_b = _expected_acf_terms(segs, float(tau), fit_lags)
        numerator = shares[:, None] * big_a[None, 1:] + big_b[None, 1:]
        model = numerator / (shares[:, None] * big_a[0] + big_b[0])
        cost = ((model[:, keep] - target[keep]) ** 2).sum(axis=1)
        i = int(np.argmin(cost))
        if cost[i] < best[0]:
            best = (float(cost[i]), float(tau), float(shares[i]))
    return best[1], best[2]


def first_below(values: np.ndarray, level: float) -> float:
    """The first lag (s, linear between grid lags) where ``values`` falls below ``level``; inf if never."""
    for k in range(1, len(values)):
        if np.isfinite(values[k]) and values[k] < level:
            v0, v1 = values[k - 1], values[k]
            return DT * (k - 1 + (v0 - level) / (v0 - v1))
    return math.inf


def inflations(tau_s: float, share: float, measured: np.ndarray) -> tuple[float, float, float]:
    """``(f_GM, f_mix, f_int)``: std inflation of a Markov error (tau), of the fitted Markov-plus-white
    one, and model-free from the measured autocorrelation (summed to its first lag <= 0)."""
    rho = math.exp(-DT / tau_s)
    gm = (1.0 + rho) / (1.0 - rho)
    total = 1.0
    for value in measured[1:]:
        if not np.isfinite(value) or value <= 0.0:
            break
        total += 2.0 * value
    return math.sqrt(gm), math.sqrt((1.0 - share) + share * gm), math.sqrt(total)


# --- the report ---------------------------------------------------------------------------------
def _fmt(value: float, width: int = 6, digits: int = 2) -> str:
    if not math.isfinite(value):
        return f"{'-' if math.isnan(value) else 'inf':>{width}}"
    return f"{value:>{width}.{digits}f}"


@dataclass
class AxisFigures:
    std_m: float      # the innovations' std after the mean / trend removal
    tau_e_s: float    # first lag below 1/e
    tau_s: float      # Gauss-Markov fit
    share: float      # its Markov part
    f_gm: float
    f_mix: float
    f_int: float

    @property
    def white_equivalent_m(self) -> float:
        """The std a white error would need to carry the same information over long spans:
        ``std * f_int`` (the series' long-run std; a lower bound where the trend was removed)."""
        return self.std_m * self.f_int


def report(title: str, fi: FixInnovations, labels: np.ndarray, order: int, fit_max_s: float,
           dead_reckoning: bool = False) -> dict[str, AxisFigures]:
    """Print one setting's figures over the fixes with ``labels >= 0`` (one segment per label)."""
    applied = sum(s in ("applied", "recovered") for s in fi.status)
    keep = labels >= 0
    nu, s_diag, nis = fi.nu[keep], fi.s_diag[keep], fi.nis[keep]
    segs_used = len(np.unique(labels[keep]))
    kind = (f"{segs_used} windows, order-{order} trend removed per window" if segs_used > 1
            else "mean removed")
    print(f"\n== {title}\n   [{fi.seconds:.1f} s run; {len(fi.t)} fixes, {applied} applied, "
          f"{len(fi.t) - applied} gated; {keep.sum()} used, {kind}]")
    print("   per axis:            " + "".join(f"{a:>8}" for a in AXES))
    if dead_reckoning:
        own = s_diag - fi.r_diag[keep]  # the dead reckoning's own predicted variance, R taken out
        ends = [np.nonzero(labels == label)[0][-1] for label in np.unique(labels[keep])]
        print("   DR's own sigma at window ends, median (m) "
              + "".join(_fmt(v, 8) for v in np.sqrt(np.median(fi.s_diag[ends] - fi.r_diag[ends], axis=0))))
        print("   mean nu^2 / DR's own variance          "
              + "".join(_fmt(v, 8) for v in np.mean(nu**2 / np.maximum(own, 1e-12), axis=0)))
    else:
        print(f"   NIS mean {nis.mean():.3f} (3 if S is honest; {np.mean(nis > 7.815) * 100:.0f} % above the "
              f"95 % quantile 7.81)")
        print("   mean nu^2/S (1)      " + "".join(_fmt(v, 8, 3) for v in np.mean(nu**2 / s_diag, axis=0)))
        print("   sqrt(S) median (m)   " + "".join(_fmt(v, 8) for v in np.sqrt(np.median(s_diag, axis=0))))
    print("   mean nu (m)          " + "".join(_fmt(v, 8) for v in nu.mean(axis=0)))
    max_lag, fit_lags = round(max(LAGS_S) / DT), round(fit_max_s / DT)
    out = {}
    print("   autocorrelation at lag (s):  " + "".join(f"{lag:>6g}" for lag in LAGS_S))
    for j, axis in enumerate(AXES):
        segs = segments(fi.t[keep], nu[:, j], labels[keep], order if segs_used > 1 else 0, max_lag)
        measured = acf(segs, max_lag)
        std = math.sqrt(sum(float(g.x @ g.x) for g in segs) / sum(len(g.x) for g in segs))
        tau, share = fit_markov(segs, measured, fit_lags)
        out[axis] = AxisFigures(std, first_below(measured, math.exp(-1.0)), tau, share,
                                *inflations(tau, share, measured))
        print(f"   {axis:>5} (std {std:6.3f} m)     " + "".join(_fmt(measured[round(lag / DT)])
                                                           for lag in LAGS_S))
    print("   axis  tau(1/e) s  tau fit s  Markov a   f_GM  f_mix  f_int  white-equivalent std "
          "(std x f_int) m")
    for axis, f in out.items():
        tau = f"{'>=100':>8}" if f.tau_s >= 99.0 else _fmt(f.tau_s, 8)
        print(f"   {axis:>5}  {_fmt(f.tau_e_s, 9)}  {tau}   {f.share:7.2f}  {_fmt(f.f_gm, 5, 1)}  "
              f"{_fmt(f.f_mix, 5, 1)}  {_fmt(f.f_int, 5, 1)}  {_fmt(f.white_equivalent_m, 8)}")
    return out


def dead_reckoning_schedule(window_s: float, anchor_s: float, aided: tuple[float, float, float]
                            ) -> tuple[Schedule, Callable[[np.ndarray], np.ndarray]]:
    """Windows of ``window_s`` with the fixes informing nothing, each after ``anchor_s`` of fixes at
    ``aided`` std (the first from the file's start state): the std per fix, and each fix's window
    label (-1 in an anchoring stretch)."""
    cycle = window_s + anchor_s

    def label(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        return np.where(np.mod(t, cycle) < window_s, np.floor_divide(t, cycle), -1).astype(int)

    def schedule(t: float) -> tuple[float, float, float]:
        return (NO_INFORMATION_STD,) * 3 if label(np.array([t]))[0] >= 0 else aided

    return schedule, label


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bag", nargs="?", default=str(DATA / "comma2k19_ex1"),
                        help="the car bag (default ../shared/data/comma2k19_ex1 beside the repository)")
    parser.add_argument("--params", default=str(REPO / "params" / "car_comma2k19.yaml"),
                        help="estimator parameter file (default params/car_comma2k19.yaml)")
    parser.add_argument("--large-std", type=float, default=20.0,
                        help="horizontal fix std of the 'large' setting, m (vertical twice it; default 20)")
    parser.add_argument("--window-s", type=float, default=10.0, help="dead-reckoning windows, s (default 10)")
    parser.add_argument("--anchor-s", type=float, default=5.0,
                        help="fixes at the file's std between dead-reckoning windows, s (default 5)")
    parser.add_argument("--detrend", type=int, default=1, choices=(0, 1, 2),
                        help="polynomial order removed per dead-reckoning window (default 1: linear)")
    parser.add_argument("--skip-s", type=float, default=5.0,
                        help="filter settings: the first seconds left out (start-up; default 5)")
    parser.add_argument("--fit-max-s", type=float, default=3.0,
                        help="Gauss-Markov fit over lags up to this, s (default 3)")
    parser.add_argument("--first-s", type=float, default=math.inf,
                        help="only the bag's first seconds (default: all of it)")
    parser.add_argument("--sweep", action="store_true",
                        help="also the NIS and lag-0.1 s figures at other multiples of the receiver's std")
    return parser


def sweep(bag: Path, setup: NodeSetup, skip_s: float, first_s: float) -> None:
    """The NIS and lag-0.1 s figures with the fix std at multiples of the receiver's."""
    print("\n== sweep: fix std = factor x receiver's (2/2/4 m); NIS mean (3 if honest), per-axis "
          "nu^2/S, lag-0.1 s autocorrelation")
    print("   factor    NIS  along^2/S cross^2/S   U^2/S   acf(0.1 s) along cross     U  gated")
    for factor in (0.05, 0.1, 0.25, 0.5, 1.0, math.sqrt(10.0)):
        e, n, u = (factor * v for v in RECEIVER_STD)
        fi = run(bag, setup, (e, n, u), first_s=first_s)
        keep = fi.t >= fi.t[0] + skip_s
        ratio = np.mean(fi.nu[keep] ** 2 / fi.s_diag[keep], axis=0)
        lag1 = [acf(segments(fi.t[keep], fi.nu[keep, j], np.zeros(keep.sum(), int), 0, 1), 1)[1]
                for j in (3, 4, 2)]
        gated = sum(s not in ("applied", "recovered") for s in fi.status)
        print(f"   {factor:6.2f} {fi.nis[keep].mean():6.3f}  {ratio[3]:9.3f} {ratio[4]:9.3f} "
              f"{ratio[2]:7.3f}            {lag1[0]:5.2f} {lag1[1]:5.2f} {lag1[2]:5.2f}  {gated:5d}")


def print_summary(found: dict[str, dict[str, AxisFigures]], file_std: tuple[float, float, float]) -> None:
    """Each setting's white-equivalent std per axis, and its multiple of the receiver's."""
    print(f"\n== summary: white-equivalent std (m), and (x) against the receiver's 2 / 4 m; the file uses"
          f" {file_std[0]:g} / {file_std[2]:g} m = x{file_std[0] / RECEIVER_STD[0]:.2f}")
    print("   setting          " + "".join(f"{a:>18}" for a in SUMMARY_AXES))
    for name, figures in found.items():
        cells = []
        for axis in SUMMARY_AXES:
            f = figures[axis]
            receiver = RECEIVER_STD[2] if axis == "U" else RECEIVER_STD[0]
            cells.append(f"{f.white_equivalent_m:6.2f} m (x{f.white_equivalent_m / receiver:4.2f})")
        print(f"   {name:<16} " + "".join(f"{c:>18}" for c in cells))


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    bag = Path(args.bag)
    if not (bag / "metadata.yaml").is_file() and not bag.is_file():
        parser.error(f"{bag}: no such bag (the car recording is ../shared/data/comma2k19_ex1 beside the "
                     f"repository; see ../shared/data/README.md)")
    if not Path(args.params).is_file():
        parser.error(f"{args.params}: no such parameter file")
    started = time.perf_counter()
    setup = load_node_setup(args.params)
    file_std = tuple(float(v) for v in setup.config.gnss_default_std_m)
    large = (args.large_std, args.large_std, 2.0 * args.large_std)
    schedule, window_of = dead_reckoning_schedule(args.window_s, args.anchor_s, file_std)
    print(f"{bag.name} with {Path(args.params).name}: each fix's innovation nu = fix minus prediction "
          f"(ENU; along/across the filter's own velocity), truth not read; 0.1 s grid.")
    found = {}
    try:
        for name, std in (("receiver", RECEIVER_STD), ("file", file_std), ("large", large)):
            fi = run(bag, setup, std, first_s=args.first_s)
            labels = np.where(fi.t >= fi.t[0] + args.skip_s, 0, -1)
            found[name] = report(f"{name}: fix std {std[0]:g} / {std[1]:g} / {std[2]:g} m (E/N/U), "
                                 f"the first {args.skip_s:g} s left out", fi, labels, 0, args.fit_max_s)
        fi = run(bag, setup, file_std, schedule, args.first_s)
        found["dead reckoning"] = report(
            f"dead reckoning: fixes minus IMU + CAN speed + NHC, {args.window_s:g} s windows (fix std "
            f"{NO_INFORMATION_STD:g} m), each after {args.anchor_s:g} s at the file's std", fi,
            window_of(fi.t), args.detrend, args.fit_max_s, dead_reckoning=True)
        if args.sweep:
            sweep(bag, setup, args.skip_s, args.first_s)
    except BagError as error:
        print(f"gnss_correlation: error: {error}", file=sys.stderr)
        return 1
    print_summary(found, file_std)
    print(f"\ntotal {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
