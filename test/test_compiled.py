"""The compiled filter step (:mod:`sins_ukf_core.compiled`) against the numpy reference, for every
configuration it covers, and what happens where it does not.

Tolerance (rounding only). The two paths do the same arithmetic in a different order (BLAS
kernels, sums, the linear translation folded into one product in numpy's), so they round
differently. The largest such rounding is the ECEF position's own: its unit in the last place is
9.3e-10 m at the Earth's surface, and every sigma point's position error about the centre is a
difference of two such positions, so each covariance entry may differ by ~1e-9 m relative to a
position spread of metres, and the estimate follows at the same relative size. The checks allow
1e-7 of each covariance entry's scale ``sqrt(P_ii P_jj)``, and 1e-6 of each error's own sigma for
the state: a hundred times the 1e-9 to 1e-10 measured over 3000 steps, and a million times smaller
than any difference a wrong formula makes (a dropped coning term moves the attitude by 1e-4 of
its sigma in one step at these rates).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass

import numpy as np
import pytest
from test_mechanization import SPIN_8_CIRCLING

from sins_ukf_core import compiled
from sins_ukf_core import quaternion as quat
from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.estimator import Estimator
from sins_ukf_core.sim.trajectory import Manoeuvring, Truth

pytestmark = pytest.mark.skipif(compiled.load() is None, reason=f"no numba: {compiled.unavailable_reason()}")

NOISE = {"accel_noise_std_m_s2": 0.05, "gyro_noise_std_rad_s": 0.005}
FORMULATIONS = [("input", 15), ("input", 21), ("measurement", 16), ("measurement", 28)]
CONFIGURATIONS = [(role, states, attitude, integrator) for role, states in FORMULATIONS
                  for attitude in ("multiplicative", "additive") for integrator in ("second_order", "study")]


@dataclass(frozen=True)
class Motion:
    """Noisy readings of a truth, from which both filters start."""

    truth: Truth
    accel_b: np.ndarray
    gyro_b: np.ndarray

    @classmethod
    def of(cls, truth: Truth, seed: int = 11) -> Motion:
        rng = np.random.default_rng(seed)
        return cls(truth, truth.f_b + NOISE["accel_noise_std_m_s2"] * rng.standard_normal(truth.f_b.shape),
                   truth.w_ib_b + NOISE["gyro_noise_std_rad_s"] * rng.standard_normal(truth.w_ib_b.shape))


# The manoeuvring trajectory from 38 s, at 50 Hz: turns at 0.14 to 0.2 rad/s, a climb, accelerating
# at up to 3 m/s^2 at 30 m/s (its first 20 s are at rest); and a coning motion, 8 rad/s spin with a
# precession of 1 rad/s at 30 deg nutation, circling at 0.5 rad/s on 50 m, at 200 Hz.
MANOEUVRING = Motion.of(Manoeuvring(duration_s=60.0).truth(38.0 + np.arange(501) / 50.0))
SPINNING = Motion.of(SPIN_8_CIRCLING.truth(np.arange(801) / 200.0))
MOTIONS = {"manoeuvring": MANOEUVRING, "spinning": SPINNING}


def pair(motion: Motion = MANOEUVRING, batch_shape=(), **settings):
    """The same filter with the compiled step and with the numpy one, started at the truth."""
    out = []
    truth = motion.truth
    for backend in ("auto", "numpy"):
        est = Estimator(EstimatorConfig(**NOISE, **settings, step_backend=backend), batch_shape)
        est.initialize(truth.t[0], truth.r_e[0], truth.v_e[0], truth.q_eb[0], motion.accel_b[0],
                       motion.gyro_b[0])
        out.append(est)
    fast, reference = out
    assert fast.step_backend == "compiled", fast.step_backend_reason
    assert reference.step_backend == "numpy"
    return fast, reference


def assert_equivalent(fast: Estimator, reference: Estimator) -> None:
    """The two filters' estimates within 1e-6 of their sigma, covariances within 1e-7 of their scale."""
    assert fast.t == reference.t
    p = reference.p
    scale = np.sqrt(np.abs(np.diagonal(p, 0, -2, -1)))
    allowed = 1e-7 * scale[..., :, None] * scale[..., None, :] + 1e-300
    np.testing.assert_array_less(np.abs(fast.p - p), allowed)
    a, b = fast.solution(), reference.solution()
    for field, cov in (("r_e", "cov_r_e"), ("v_e", "cov_v_e")):
        sigma = np.sqrt(np.diagonal(getattr(b, cov), 0, -2, -1))
        np.testing.assert_array_less(np.abs(getattr(a, field) - getattr(b, field)), 1e-6 * sigma)
    # The attitude difference as a rotation vector in ECEF axes, against its sigma there.
    difference = quat.log(quat.multiply(b.q_eb, quat.conjugate(a.q_eb)))
    sigma = np.sqrt(np.diagonal(b.cov_theta_e, 0, -2, -1))
    np.testing.assert_array_less(np.abs(difference), 1e-6 * sigma)


def run(fast, reference, steps, motion=MANOEUVRING, every=25, numpy_steps=0, **step_kwargs):
    """Both filters through the motion, compared every ``every`` steps; ``numpy_steps``: how many
    steps the compiled one may hand to numpy (none unless a repair is due: every call must have the
    one signature compiled, or it would be refused)."""
    for k in range(1, steps + 1):
        results = [est.step(motion.truth.t[k], motion.accel_b[k], motion.gyro_b[k], **step_kwargs)
                   for est in (fast, reference)]
        assert results[0] == results[1]
        if k % every == 0:
            assert_equivalent(fast, reference)
    assert_equivalent(fast, reference)
    assert fast._advance.__self__.numpy_steps == numpy_steps


@pytest.mark.parametrize("motion", MOTIONS)
@pytest.mark.parametrize(("imu_role", "states", "attitude", "integrator"), CONFIGURATIONS)
def test_the_compiled_step_is_the_numpy_step_to_rounding(imu_role, states, attitude, integrator, motion):
    """Every covered configuration, over 8 s of the manoeuvres and 4 s of the coning motion."""
    fast, reference = pair(MOTIONS[motion], imu_role=imu_role, filter_states=states, attitude=attitude,
                           integrator=integrator)
    run(fast, reference, 400 if motion == "manoeuvring" else 800, MOTIONS[motion])
    assert fast.covariance_repairs == reference.covariance_repairs == 0


@pytest.mark.parametrize(("imu_role", "states"), FORMULATIONS)
def test_a_batch_of_filters_is_the_numpy_batch_to_rounding(imu_role, states):
    """Three filters at different starts: each compiled filter reads its own row of the batch's
    gravity reference, which the batch moves as one."""
    fast, reference = pair(MANOEUVRING, (3,), imu_role=imu_role, filter_states=states)
    for est in (fast, reference):
        est.x[..., :3] += np.array([[0.0, 0.0, 0.0], [30.0, -20.0, 10.0], [-60.0, 40.0, 5.0]])
    run(fast, reference, 200)


def _aids(est: Estimator, k: int, batch_shape) -> list:
    """The aiding at MANOEUVRING's reading ``k``: a wheel speed 0.2 m/s off the truth's, the
    constraint; every 10th reading a fix 1.5 m off, every 10th from the 5th a GNSS velocity."""
    from sins_ukf_core import earth
    truth, t = MANOEUVRING.truth, MANOEUVRING.truth.t[k]
    v_b = quat.rotate(quat.conjugate(truth.q_eb[k]), truth.v_e[k])
    lat, lon, h = earth.ecef_to_geodetic(truth.r_e[k] + np.array([1.5, 0.0, 0.0]))
    aids = [est.aiding.wheel_speed(t, float(v_b[0]) + 0.2, 0.05), est.aiding.non_holonomic(t, batch_shape)]
    if k % 10 == 0:
        aids.append(est.aiding.fix(t, lat, lon, h, np.eye(3)))
    if k % 10 == 5:
        v_enu = earth.dcm_ecef_from_enu(lat, lon).T @ truth.v_e[k]
        aids.append(est.aiding.velocity_enu(t, v_enu, lat, lon, 0.01 * np.eye(3)))
    return aids


@pytest.mark.parametrize("batch_shape", [(), (2,)])
@pytest.mark.parametrize(("imu_role", "states"), [("input", 21), ("measurement", 28)])
def test_aided_the_compiled_updates_are_the_numpy_ones_to_rounding(imu_role, states, batch_shape):
    """Fixes (with a lever arm, 1.5 m off the truth on one axis), wheel speeds 0.2 m/s off, the
    non-holonomic constraint and a GNSS velocity between the readings (50 Hz): every update through
    the compiled kernels (:mod:`sins_ukf_core.compiled.update`) and through numpy, the same
    outcomes, the states within the step's tolerance, none handed to numpy."""
    fast, reference = pair(MANOEUVRING, batch_shape, imu_role=imu_role, filter_states=states,
                           gnss_lever_arm_m=(0.5, -0.3, 1.2), wheel_lever_arm_m=(-1.0, 0.0, -0.3))
    truth = MANOEUVRING.truth
    for k in range(1, 201):
        for est in (fast, reference):
            est.step(truth.t[k], MANOEUVRING.accel_b[k], MANOEUVRING.gyro_b[k])
        for fast_obs, reference_obs in zip(_aids(fast, k, batch_shape), _aids(reference, k, batch_shape),
                                           strict=True):
            assert fast.fuse(fast_obs).status == reference.fuse(reference_obs).status
        if k % 25 == 0:
            assert_equivalent(fast, reference)
    assert fast._updates.numpy_updates == 0
    assert dict(fast.gate.counters["gnss_position"]) == dict(reference.gate.counters["gnss_position"])
    assert fast.gate.counters["gnss_position"]["applied"] > 0
    assert fast.gate.counters["wheel_velocity"]["applied"] > 0


@pytest.mark.parametrize(("imu_role", "states"), FORMULATIONS)
def test_the_gravity_reference_moves_as_the_numpy_one_does(imu_role, states):
    """With a 2 m refresh distance the reference moves every few steps (the kernel asks, the
    wrapper moves it and runs the step again); the moves and the results match numpy's."""
    fast, reference = pair(imu_role=imu_role, filter_states=states)
    moves = []
    for est in (fast, reference):
        est.model.cloud_gravity.refresh_m = 2.0
    models = [None, None]
    counts = [0, 0]
    for k in range(1, 201):
        for i, est in enumerate((fast, reference)):
            est.step(MANOEUVRING.truth.t[k], MANOEUVRING.accel_b[k], MANOEUVRING.gyro_b[k])
            current = est.model.cloud_gravity.current()
            counts[i] += current is not models[i]
            models[i] = current
        moves.append(tuple(counts))
    assert counts[0] == counts[1] > 20
    assert moves == [(a, a) for a, _ in moves]
    assert_equivalent(fast, reference)


@pytest.mark.parametrize(("imu_role", "states"), FORMULATIONS)
def test_sub_steps_saturation_and_a_readings_own_covariance(imu_role, states):
    """A gap sub-stepped, a saturated reading (predict only), and per-reading covariances with
    body-axis accelerometer noise that is not isotropic (rotated into ECEF by the input model)."""
    fast, reference = pair(imu_role=imu_role, filter_states=states, max_step_s=0.007, accel_range_m_s2=9.0)
    r = np.diag([0.003, 0.002, 0.004, 2e-5, 3e-5, 4e-5])
    r[0, 1] = r[1, 0] = 0.001
    run(fast, reference, 150, r=r)
    assert fast.counters["sub_stepped"] == reference.counters["sub_stepped"] > 100
    assert fast.counters["saturated"] == reference.counters["saturated"] > 10


def test_a_covariance_that_needs_repair_takes_the_numpy_step():
    fast, reference = pair(imu_role="input", filter_states=21)
    for est in (fast, reference):
        est.p[0, 0] = -1.0
    run(fast, reference, 5, numpy_steps=1)
    assert fast.covariance_repairs == reference.covariance_repairs >= 1


@pytest.mark.parametrize(("imu_role", "states"), FORMULATIONS)
def test_a_result_that_is_not_finite_is_none_on_both_paths(imu_role, states):
    """The estimator refuses such a step as ``numerical`` and keeps its state; the compiled step
    checks the result itself (a NaN velocity stands in for finite input that overflowed)."""
    fast, reference = pair(imu_role=imu_role, filter_states=states)
    x = reference.x.copy()
    x[3] = np.nan
    y = np.concatenate((MANOEUVRING.accel_b[1], MANOEUVRING.gyro_b[1]))
    for est in (fast, reference):
        assert est._advance(est.filter, x, est.p, 0.02, y, est._r_default, True, 1) is None


def test_rk4_and_a_missing_numba_take_the_numpy_step_and_say_why(monkeypatch):
    est = Estimator(EstimatorConfig(integrator="rk4"))
    assert est.step_backend == "numpy"
    assert "rk4" in est.step_backend_reason
    monkeypatch.setattr(compiled, "_kernel", None)
    monkeypatch.setattr(compiled, "_unavailable", "ModuleNotFoundError: No module named 'numba'")
    est = Estimator(EstimatorConfig())
    assert est.step_backend == "numpy"
    assert est.step_backend_reason == "ModuleNotFoundError: No module named 'numba'"
    truth = MANOEUVRING.truth
    est.initialize(truth.t[0], truth.r_e[0], truth.v_e[0], truth.q_eb[0], truth.f_b[0], truth.w_ib_b[0])
    assert est.step(truth.t[1], truth.f_b[1], truth.w_ib_b[1]).status == "updated"


def test_the_kernels_cache_goes_stale_with_the_files_it_compiles_in():
    """numba's cache checks only the file of the cached function (step.py): its fingerprint of the
    others must follow them, or an edit to cloud.py would run stale cached code. The build writes
    it (``python -m sins_ukf_core.compiled``, run by scripts/env.sh)."""
    from sins_ukf_core.compiled import step
    assert step.SOURCES_SHA256 == compiled.sources_sha256(), (
        "stale: run python -m sins_ukf_core.compiled (scripts/env.sh does) to rewrite it")
    # Likewise the measurement models' kernels (compiled/model_kernels.py: points.py, earth.py, ...).
    from sins_ukf_core.compiled import model_kernels
    assert model_kernels.SOURCES_SHA256 == compiled.sources_sha256(names=compiled.MODEL_SOURCES), (
        "stale: run python -m sins_ukf_core.compiled (scripts/env.sh does) to rewrite it")
    # And the smoother's (compiled/smoothing.py: cloud.py's Cholesky solve, step.py's symmetrize).
    from sins_ukf_core.compiled import smoothing
    assert smoothing.SOURCES_SHA256 == compiled.sources_sha256(names=compiled.SMOOTHING_SOURCES), (
        "stale: run python -m sins_ukf_core.compiled (scripts/env.sh does) to rewrite it")


def test_the_build_rewrites_a_stale_sources_hash(tmp_path):
    """On a copy of the package's files: an edit to cloud.py (or constants.py) changes the hash,
    refresh_sources_hash writes the new one into step.py (nothing else), and then has nothing to do."""
    folder = tmp_path / "sins_ukf_core" / "compiled"
    folder.mkdir(parents=True)
    for name in ("step.py", "cloud.py"):
        shutil.copy(compiled.HERE / name, folder / name)
    shutil.copy(compiled.HERE.parent / "constants.py", folder.parent / "constants.py")
    before = (folder / "step.py").read_text(encoding="utf-8")
    assert not compiled.refresh_sources_hash(folder)
    with open(folder.parent / "constants.py", "a", encoding="utf-8") as stream:
        stream.write("\n# an edit\n")
    new_hash = compiled.sources_sha256(folder)
    assert new_hash != compiled.sources_sha256()
    assert compiled.refresh_sources_hash(folder)
    after = (folder / "step.py").read_text(encoding="utf-8")
    assert f'SOURCES_SHA256 = "{new_hash}"' in after
    assert [a for a, b in zip(before.splitlines(), after.splitlines(), strict=True) if a != b] == [
        line for line in before.splitlines() if line.startswith("SOURCES_SHA256 = ")]
    assert not compiled.refresh_sources_hash(folder)


def test_a_node_where_the_step_is_not_cached_runs_numpy_and_compiles_it_in_a_child(monkeypatch):
    """compile_elsewhere (the node's start): nothing compiles in this process; a child process at
    low priority does, for the next start, told to end with this process."""
    started = []

    class Child:
        pid = 4242

        def poll(self):
            return None

    def popen(argv, **kwargs):
        started.append(argv)
        return Child()

    monkeypatch.setattr(compiled, "_kernel", None)
    monkeypatch.setattr(compiled, "_unavailable", None)
    monkeypatch.setattr(compiled, "_child", None)
    monkeypatch.setattr(compiled, "cached", lambda: False)
    monkeypatch.setattr(compiled.subprocess, "Popen", popen)
    monkeypatch.setattr(compiled.atexit, "register", lambda function: None)
    compiled.compile_elsewhere()
    assert started == [[sys.executable, "-m", "sins_ukf_core.compiled", "--nice", "--parent",
                        str(os.getpid())]]
    est = Estimator(EstimatorConfig())
    assert est.step_backend == "numpy"
    assert "next start" in est.step_backend_reason and "pid 4242" in est.step_backend_reason
    assert "stopped with this process if unfinished" in est.step_backend_reason


def test_the_background_compile_never_outlives_its_parent(tmp_path):
    """A parent that starts the child as compile_elsewhere does (a cold cache: it compiles for tens of
    seconds) and exits at once: the child is gone within seconds, and the parent said so; one that is
    killed (no exit handler) takes its child with it too (the parent-death signal)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    code = ("import sys; from sins_ukf_core import compiled; compiled.compile_elsewhere(); "
            "print(compiled._child.pid, flush=True); "
            "sys.stdin.readline() if sys.argv[1] == 'wait' else None")
    for how in ("exit", "kill"):
        parent = subprocess.Popen([sys.executable, "-c", code, "wait" if how == "kill" else "exit"],
                                  env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
        child_pid = int(parent.stdout.readline())
        if how == "kill":
            time.sleep(1.0)  # the child is up and has asked for the signal
            parent.kill()
        _, stderr = parent.communicate(timeout=60)
        if how == "exit":
            assert f"stopped the unfinished compilation of the filter step (pid {child_pid})" in stderr
        deadline = time.monotonic() + 10.0
        while _running(child_pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _running(child_pid), f"the compile outlived its parent ({how})"


def _running(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, ended and not yet reaped by init, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("cache", ["warm", "cold"])
def test_cached_tells_a_warm_cache_from_a_cold_one(cache, tmp_path):
    """In a process of its own (numba reads NUMBA_CACHE_DIR at import): the cache scripts/env.sh
    filled, and an empty one."""
    env = dict(os.environ)
    if cache == "cold":
        env["NUMBA_CACHE_DIR"] = str(tmp_path)
    code = "from sins_ukf_core import compiled; print(compiled.cached())"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60,
                         check=True).stdout.strip()
    assert out == str(cache == "warm")


@pytest.mark.parametrize("motion", MOTIONS)
@pytest.mark.parametrize(("imu_role", "states"), FORMULATIONS)
def test_interval_means_take_the_compiled_step_to_rounding(imu_role, states, motion):
    """``imu_output: interval_mean``: the input role's kernel takes the bound samples the model makes,
    the measurement role's shifts its interval itself; sub-steps too (on the manoeuvres, 3 a reading)."""
    settings = {"max_step_s": 0.007} if motion == "manoeuvring" else {}
    fast, reference = pair(MOTIONS[motion], imu_role=imu_role, filter_states=states,
                           imu_output="interval_mean", **settings)
    run(fast, reference, 200, MOTIONS[motion])
