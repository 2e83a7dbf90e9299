# Long-running checks that are not part of the test suite (see docs/reliability.md).
PYTHON ?= .venv/bin/python

.PHONY: test lint soak soak-quick faults fuzz-nightly

test:
	$(PYTHON) -m pytest -q

lint:
	.venv/bin/ruff check .

# One hour of simulated ADIS16354 at 819.2 Hz through the 28-state filter (~15 min of CPU).
soak:
	$(PYTHON) bench/soak.py | tee docs/soak.txt

soak-quick:
	$(PYTHON) bench/soak.py --duration 120 --block 60

# The ROS-graph fault scenarios with a burst of 10 000 messages, printing what they observed.
faults:
	$(PYTHON) bench/faults.py

# The fuzz tests with 50 000 examples each (the suite runs 1500).
fuzz-nightly:
	HYPOTHESIS_PROFILE=nightly $(PYTHON) -m pytest -q test/test_fuzz_estimator.py test/test_fuzz_node.py
