"""The gate's and health monitor's decisions for one filter in plain Python (sins_ukf_core.masks
SCALARS) decide as numpy's (ARRAYS) bit for bit: each operation over the values a decision meets
(bools, numpy's bool scalars and 0-d arrays, floats with NaN, infinities and signed zeros), and
whole faulted runs (a gyro burst standing still: refusals, the health monitor's doubt, its
inflation and re-initialisation, the gate's recovery; a drive with wheel speeds and NHC) whose
every published estimate, std and counter is the same with either."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from sins_ukf_core.masks import ARRAYS, SCALARS, decisions_for
from sins_ukf_core.sim.faults import Fault, fault_run

MASKS = (True, False, np.True_, np.False_, np.array(True), np.array(False))
NUMBERS = (0.0, -0.0, 1.5, -2.0, 1e300, math.inf, -math.inf, math.nan, np.float64(3.25), np.array(7.0),
           np.float64(np.nan))


def _same(a, b) -> bool:
    """Equal as the decisions use them: the same value, a NaN for a NaN, the same sign of zero."""
    a, b = np.asarray(a), np.asarray(b)
    floats = a.dtype.kind == "f" and b.dtype.kind == "f"
    return (a.shape == b.shape and np.array_equal(a, b, equal_nan=floats)
            and bool(np.all(np.signbit(a) == np.signbit(b))))


def test_one_filter_takes_the_scalar_decisions_and_a_batch_numpys():
    assert decisions_for(()) is SCALARS
    assert decisions_for((2,)) is ARRAYS and decisions_for((1,)) is ARRAYS


@pytest.mark.parametrize("mask", MASKS)
def test_mask_operations_agree(mask):
    assert SCALARS.negated(mask) == bool(ARRAYS.negated(mask))
    assert SCALARS.count(mask) == ARRAYS.count(mask)
    assert SCALARS.first(mask) == ARRAYS.first(mask)
    assert SCALARS.none(mask) == ARRAYS.none(mask) and ARRAYS.none(mask).shape == ()
    for a, b in itertools.product(NUMBERS, repeat=2):
        assert _same(SCALARS.where(mask, a, b), ARRAYS.where(mask, a, b)), (mask, a, b)
    assert SCALARS.every(mask) == ARRAYS.every(mask)
    assert SCALARS.mask(mask) == bool(ARRAYS.mask(mask)) and type(SCALARS.mask(mask)) is bool
    innovation, first = np.arange(3.0), -np.arange(3.0)
    assert _same(SCALARS.select(mask, innovation, first, 1), ARRAYS.select(mask, innovation, first, 1))


@pytest.mark.parametrize("count", (0, 1, 7))
def test_count_operations_agree(count):
    """The schedule's per-filter counts (readings of a still run, quiet windows): ints either way."""
    for bound in (0, 3, 8):
        assert SCALARS.minimum(count, bound) == ARRAYS.minimum(count, bound)
    assert SCALARS.total(count) == ARRAYS.total(count) and type(SCALARS.total(count)) is int
    assert SCALARS.over(count, ()) == ARRAYS.over(count, ()) and type(SCALARS.over(count, ())) is int
    assert np.array_equal(ARRAYS.over(count, (2,)), [count, count])


@pytest.mark.parametrize("value", NUMBERS)
def test_number_operations_agree(value):
    assert SCALARS.isnan(value) == bool(ARRAYS.isnan(value))
    assert SCALARS.finite(value) == ARRAYS.finite(value)
    assert _same(SCALARS.number(value), ARRAYS.number(value))
    assert type(SCALARS.number(value)) is float
    for gate in NUMBERS:
        assert (SCALARS.number(value) <= gate) == bool(ARRAYS.number(value) <= gate)


def _run(monkeypatch, decisions, motion: str, aid: str, fault: Fault, overrides: dict):
    with monkeypatch.context() as patch:
        for module in ("sins_ukf_core.gate", "sins_ukf_core.health", "sins_ukf_core.measurements.schedule"):
            patch.setattr(f"{module}.decisions_for", lambda batch_shape: decisions)
        return fault_run(fault, motion, 40.0, seed=1, aid=aid, **overrides)


@pytest.mark.parametrize("motion,aid,fault,overrides", [
    ("still", "gnss_velocity", Fault("gyro_burst", 20.0, 1.0, 3.0), {}),
    # the window's test on (off by default): measured, it finds a second inconsistency and its
    # consistency again (inconsistent 2, inflated 2, consistent_again 1; 1, 1, 0 with it off)
    ("still", "gnss_velocity", Fault("gyro_burst", 20.0, 1.0, 3.0), {"health_probability": 0.5}),
    ("driving", "wheel", Fault("accel_burst", 20.0, 1.0, 150.0), {}),
    # the self-aiding schedule's zero-motion decisions: levelled at rest, ZUPT and ZARU, the burst
    # contradicting a ZUPT (withheld for the rest of the interval), ZARUs refused as turning and
    # left unconfirmed, the continuous gravity until the first GNSS velocity
    ("still", "gnss_velocity", Fault("gyro_burst", 20.0, 1.0, 3.0),
     {"init_mode": "static_levelling", "zupt_enabled": True, "zaru_enabled": True}),
])
def test_faulted_runs_are_the_same_with_either(monkeypatch, motion, aid, fault, overrides):
    fast, reference = (_run(monkeypatch, decisions, motion, aid, fault, overrides)
                       for decisions in (SCALARS, ARRAYS))
    assert fast.estimator.gate._ops is SCALARS and reference.estimator.gate._ops is ARRAYS
    for name in ("position_error_m", "position_std_m", "velocity_error_m_s", "velocity_std_m_s"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(reference, name), err_msg=name)
    assert fast.estimator.health_counters == reference.estimator.health_counters
    assert {k: dict(v) for k, v in fast.estimator.aiding_counters.items()} == \
        {k: dict(v) for k, v in reference.estimator.aiding_counters.items()}
    # one filter's kept decisions stay Python's (a NumPy scalar or 0-d array there made every mask
    # after it NumPy's, 0.1-0.5 us each: bench_updates' fix 78 -> 63 us without them)
    health = fast.estimator.gate.health.state
    assert type(health.doubt_since) is float and type(health.reinit_due) is bool, health[:2]
    assert all(type(since) is float for since, _ in fast.estimator.gate._sensors.values())
    # the runs meet what the decisions decide: refusals, and the monitor's doubt
    counters = fast.estimator.aiding_counters
    assert sum(c["gated"] for c in counters.values()) >= 1
    assert fast.estimator.health_counters["inconsistent"] >= 1
    if "health_probability" in overrides:
        assert fast.estimator.health_counters["consistent_again"] >= 1
    if "zupt_enabled" in overrides:
        assert fast.estimator.self_aiding._ops is SCALARS and reference.estimator.self_aiding._ops is ARRAYS
        zupt, zaru = counters["zero_velocity"], counters["zero_angular_rate"]
        assert zupt["contradicted"] >= 1 and zupt["withheld"] >= 1 and zupt["applied"] >= 1, zupt
        assert zaru["turning"] >= 1 and zaru["unconfirmed"] >= 1 and zaru["applied"] >= 1, zaru
        assert counters["gravity_continuous"]["applied"] >= 1
        assert type(fast.estimator.self_aiding._still_run) is int
