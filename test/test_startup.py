"""Start-up (issue 26 item 3): the processing path (process_bag and the estimator node, through
the filter's first step) imports no simulator, no study module, no scipy.signal / scipy.stats,
and loads the compiled step but not the smoother's kernels, which a smoothing estimator loads
as it starts; and the chi-square quantiles taken from scipy.special instead of scipy.stats are
scipy.stats'. A check of sys.modules in a fresh interpreter, not a timing."""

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
