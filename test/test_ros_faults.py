"""Faults on the ROS graph (launch-free), the scenarios of ``bench/faults.py`` at test sizes.

The IMU publisher dies and comes back (sub-stepped and re-initialised gaps, counted in
/diagnostics); the estimator process is killed and restarted mid-stream (the new one starts
from its parameters, at the origin); a burst of messages at once into an estimator process with
its default best-effort QoS (it survives, what it got is counted, latency recovers); invalid
parameters at run time (refused, old values kept, no message lost). Own ROS domain, localhost
discovery (:mod:`ros_helpers`).
"""

from __future__ import annotations

import pytest
from load_helpers import scaled
from ros_helpers import domain_id

from bench import faults

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DOMAIN = domain_id()


def test_imu_publisher_dies_and_comes_back():
    out = faults.publisher_restart(DOMAIN, per_segment=30)
    assert out["messages sent"] == out["received by the node"] == out["odometry received"] == 90
    assert out["all odometry finite"]
    # the core's gap handling, counted where the operator looks
    assert out["diagnostics: sub-stepped intervals"] == 1 and out["gap 0.3 s: status"] == "sub-stepped"
    assert out["diagnostics: reinitialisations"] == 1 and out["gap 5 s: status"] == "reinitialised"
    assert out["diagnostics: messages rejected"] == 0
    # re-initialised at the last position: no jump; sub-stepped: moved on, but by centimetres
    # (0.5 m/s^2 for 0.6 s then a 0.3 s gap: under 0.3 m/s * 0.3 s plus the step)
    assert out["gap 5 s: position jump at resume (m)"] < 1e-6
    assert 0.0 < out["gap 0.3 s: position jump at resume (m)"] < 0.2
    assert "no IMU messages in the last period" in out["diagnostics during an outage"]


def test_estimator_process_killed_and_restarted():
    out = faults.estimator_restart(DOMAIN, per_life=40, wait_for_death=False)
    assert out["killed: exit code"] == -9
    for life in (0, 1):
        assert out[f"life {life}: odometry / sent"] == "40 / 40"
        assert out[f"life {life}: finite"]
        # initialised from the parameter file (origin of the ENU frame), not from a leftover state
        assert out[f"life {life}: first position (m)"] == [0.0, 0.0, 0.0]
    # the same input from the same parameters: the same trajectory, to the digits printed
    assert out["life 0: last position (m)"] == out["life 1: last position (m)"]
    assert out["life 1: last position (m)"][0] > 0.01  # it moved (0.5 m/s^2 along x)


def test_a_burst_of_messages_at_once():
    # 2000 rather than 10 000 keeps this a few seconds; bench/faults.py runs the 10 000
    out = faults.burst(DOMAIN, size=2000, probes=20)
    assert out["estimator alive after the burst"]
    received = out["received by the node (its diagnostics)"]
    assert 0 < received <= out["sent in total (probes + burst)"]
    # everything the node got it processed and published (nothing rejected, nothing non-finite),
    # but for readings held as a suspected clock jump and stepped once the next ones decided: they
    # publish none of their own (docs/reliability.md; beside two busy processes DDS dropped the
    # burst's messages so that 3 of 344 were)
    held = out["stepped after a hold (its diagnostics)"]
    assert 0 <= held < 10
    assert out["odometry published (its diagnostics)"] + held == received
    assert out["messages rejected by the node"] == 0
    # what DDS dropped shows in the node's own count: every dropped message lies between two it got
    # (the probes before and after the burst all reach it), at the stamps' nominal period
    assert out["missed readings (its diagnostics)"] == out["dropped before the node (DDS)"]
    # latency recovers: every probe after the burst is answered, within 10x the median before
    # (measured in the same run, so a loaded machine raises both; 10x and 5 ms, that slack scaled
    # by the load factor, are a loose bound for a noisy 2-core machine: a node still draining
    # would take ~1 s)
    assert out["probes answered before / after"].split(" / ")[1] == "20 of 20"
    assert out["latency after, median (ms)"] < 10 * out["latency before, median (ms)"] + scaled(5.0)


def test_invalid_parameters_at_run_time():
    out = faults.invalid_parameters(DOMAIN, messages=60)
    refusals = {k: v for k, v in out.items() if "=" in k}
    assert len(refusals) == len(faults.INVALID_CHANGES)
    assert all(v.startswith("refused: ") for v in refusals.values()), refusals
    assert "sub-steps" in refusals["max_gap_s=3600.0"] and "read-only" in refusals["qos='reliable'"]
    # half a change of formulation (the default's imu_role input takes 15 or 21 states)
    assert "not a count of imu_role 'input'" in refusals["filter_states=28"]
    assert "not a count of imu_role 'measurement'" in refusals["imu_role='measurement'"]
    assert out["parameters unchanged"] and out["config unchanged"]
    assert out["odometry / sent"] == "60 / 60" and out["all finite"]
