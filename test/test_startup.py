"""Start-up (issue 26 item 3): the processing path (process_bag and the estimator node, through
the filter's first step) imports no simulator, no study module, no scipy.signal / scipy.stats,
and loads the compiled step but not the smoother's kernels, which a smoothing estimator loads
as it starts; and the chi-square quantiles taken from scipy.special instead of scipy.stats are
scipy.stats'. A check of sys.modules in a fresh interpreter, not a timing. And the node
subscribes to its IMU before it loads the compiled filter: the discovery runs meanwhile."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from scipy.stats import chi2

from sins_ukf_core.chi2 import chi2_quantile

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = ("sins_ukf_core.sim", "sins_ukf_core.study", "scipy.signal", "scipy.stats", "matplotlib")

_SCRIPT = """
import json, sys
import numpy as np
import {module}
from sins_ukf_ros.bags.setup import load_node_setup
from sins_ukf_ros.runner import EstimatorRunner
from sins_ukf_ros import conversions as cv
setup = load_node_setup({params!r})
runner = EstimatorRunner(setup.config, setup.options)
for k in range(3):
    reading = cv.ImuReading(1.0 + 0.01 * k, np.array([0.0, 0.0, 9.81]), np.zeros(3), None, "imu_link",
                            1_000_000_000 + 10_000_000 * k)
    runner.process_reading(reading)
print(json.dumps(sorted(sys.modules)))
"""


@pytest.mark.parametrize("module", ["sins_ukf_ros.process_bag", "sins_ukf_ros.estimator_node"])
def test_the_processing_path_imports_no_simulator_study_or_heavy_scipy(module: str) -> None:
    if module == "sins_ukf_ros.estimator_node":
        pytest.importorskip("rclpy")
    script = _SCRIPT.format(module=module, params=str(ROOT / "params" / "car_comma2k19.yaml"))
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    modules = json.loads(result.stdout.strip().splitlines()[-1])
    assert "sins_ukf_ros.runner" in modules and "sins_ukf_core.estimator" in modules  # the path ran
    found = [name for name in modules if any(name == f or name.startswith(f + ".") for f in FORBIDDEN)]
    assert found == [], found
    # the compiled step loaded (numba is a dependency here), the smoother's kernels not (0.13 s)
    assert "sins_ukf_core.compiled.step" in modules and "sins_ukf_core.compiled.smoothing" not in modules


def test_a_smoothing_estimator_loads_the_smoother_s_kernels_as_it_starts() -> None:
    """Loaded before the first reading, not at the store's first chunk or the backward pass (a
    load inside the run); each kernel with the one signature its callers use."""
    script = """
import json, sys
from sins_ukf_core.smoother import SmoothingEstimator
before = "sins_ukf_core.compiled.smoothing" in sys.modules
SmoothingEstimator()
from sins_ukf_core.compiled import smoothing
kernels = (smoothing.backward_run, smoothing.widen, smoothing.gains, smoothing.upper_triangles,
           smoothing.symmetric_from, smoothing.chunk_from_disk)
print(json.dumps([before, [len(k.signatures) for k in kernels]]))
"""
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    before, signatures = json.loads(result.stdout.strip().splitlines()[-1])
    assert before is False and signatures == [1] * 6, (before, signatures)


def test_chi2_quantile_is_scipy_stats_ppf() -> None:
    for dof in range(1, 7):
        for p in (0.0, 1e-9, 0.5, 0.9, 0.95, 0.99, 0.997, 0.9999, 1 - 1e-12):
            assert chi2_quantile(p, dof) == float(chi2.ppf(p, dof)), (p, dof)
        assert chi2_quantile(1.0, dof) == float("inf") == chi2.ppf(1.0, dof)


@pytest.mark.ros
def test_the_node_subscribes_to_its_imu_before_it_loads_the_filter(monkeypatch) -> None:
    """The node's IMU subscription and odometry publisher exist before the compiled kernels load
    (0.6-0.7 s), so the middleware's discovery of them runs meanwhile (docs/performance.md, "The
    node's start"), and readings published in that time are in the subscription's queue: stepped,
    once the node spins. The load is stood for by the runner's construction, during which a peer
    waits for the subscription's match and publishes ten readings."""
    pytest.importorskip("rclpy")
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile
    from ros_helpers import domain_id, ros_context, spin_until
    from sensor_msgs.msg import Imu

    from sins_ukf_ros import conversions as cv
    from sins_ukf_ros import estimator_node

    with ros_context(domain_id()) as (context, executor):
        peer = rclpy.create_node("peer", context=context)
        imu_pub = peer.create_publisher(Imu, "imu/data", QoSProfile(depth=50))
        odometry = []
        peer.create_subscription(Odometry, "odometry/filtered", odometry.append, 50)
        seen_at_load: dict[str, int] = {}
        runner_class = estimator_node.EstimatorRunner

        def loading_runner(*args, **kwargs):
            # As compile_elsewhere's load, before the runner: the node's subscription is there to match.
            spin_until(executor, lambda: imu_pub.get_subscription_count() == 1, timeout_s=10.0)
            seen_at_load["imu subscriptions"] = imu_pub.get_subscription_count()
            seen_at_load["odometry publishers"] = peer.count_publishers("/odometry/filtered")
            for k in range(10):
                imu_pub.publish(cv.fill_imu(Imu(), (0.0, 0.0, 9.81), (0.0, 0.0, 0.0),
                                            *cv.nanoseconds_to_stamp(1_700_000_000 * 10**9 + k * 10_000_000),
                                            "imu_link"))
            return runner_class(*args, **kwargs)

        monkeypatch.setattr(estimator_node, "EstimatorRunner", loading_runner)
        executor.add_node(peer)
        node = estimator_node.EstimatorNode(context=context)
        executor.add_node(node)
        assert seen_at_load == {"imu subscriptions": 1, "odometry publishers": 1}
        assert spin_until(executor, lambda: node.runner.counters["received"] == 10, timeout_s=10.0), \
            node.runner.counters
        assert spin_until(executor, lambda: len(odometry) == 10, timeout_s=10.0), len(odometry)
