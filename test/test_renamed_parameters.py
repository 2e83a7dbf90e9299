"""``states`` is now ``filter_states`` (issue 25 item 5: it counted the state components of the
measurement formulation, 16 and 28, and the error states of the input one, 15 and 21). Whatever
still says ``states`` (a parameter file written before, a constructor call, a read of the
attribute, a change) is taken as ``filter_states`` with a warning, never silently and never
refused; both names at once is an error."""

from __future__ import annotations

import pytest
from param_helpers import edited_params

from sins_ukf_core.config import EstimatorConfig
from sins_ukf_core.parameters import ConfigError, RenamedParameterWarning
from sins_ukf_ros.bags.setup import load_node_setup
from sins_ukf_ros.params import load_estimator_file
from sins_ukf_ros.runner import EstimatorRunner

OLD_KEY = ("\n    filter_states: 21\n", "\n    states: 15\n")


def test_the_old_name_builds_the_same_config_with_a_warning() -> None:
    with pytest.warns(RenamedParameterWarning, match="states is now called filter_states"):
        old = EstimatorConfig(imu_role="measurement", states=28)
    assert old == EstimatorConfig(imu_role="measurement", filter_states=28)
    with pytest.warns(RenamedParameterWarning):
        assert EstimatorConfig.from_dict({"imu_role": "input", "states": 15}).filter_states == 15
    with pytest.warns(RenamedParameterWarning):
        assert EstimatorConfig().replace(states=15).filter_states == 15
    with pytest.warns(RenamedParameterWarning, match="states is now called filter_states"):
        assert EstimatorConfig(filter_states=15).states == 15
    with pytest.raises(AttributeError):
        _ = EstimatorConfig().no_such_parameter


def test_both_names_at_once_are_refused() -> None:
    with pytest.raises(ConfigError, match="states and filter_states both given"):
        EstimatorConfig.from_dict({"states": 15, "filter_states": 21})
    with pytest.raises(ConfigError, match="states and filter_states both given"):
        EstimatorConfig(states=15, filter_states=21)


def test_a_parameter_file_that_still_says_states_loads_as_before(tmp_path) -> None:
    path = edited_params(tmp_path, "estimator.yaml", *OLD_KEY)
    with pytest.warns(RenamedParameterWarning, match="states is now called filter_states"):
        config, _ = load_estimator_file(path)
    assert (config.imu_role, config.filter_states) == ("input", 15)
    with pytest.warns(RenamedParameterWarning):
        assert load_node_setup(path).config == config


def test_a_change_under_the_old_name_is_the_new_ones() -> None:
    runner = EstimatorRunner(EstimatorConfig())
    with pytest.warns(RenamedParameterWarning):
        check = runner.check_changes({"states": 15})
    assert check.ok and check.deferred == ("filter_states",) and check.config.filter_states == 15


def test_the_node_takes_a_file_that_still_says_states(tmp_path, capfd) -> None:
    """The estimator node started with such a file (and with ``-p states:=...``) runs the filter it
    names, and says so on its log; it does not end start-up as for an unknown parameter."""
    import rclpy
    from rclpy.context import Context
    from ros_helpers import domain_id

    from sins_ukf_ros.estimator_node import EstimatorNode

    path = edited_params(tmp_path, "estimator.yaml", *OLD_KEY)
    domain = domain_id()
    for extra, expected in (((), 15), (("-p", "imu_role:=measurement", "-p", "states:=28"), 28)):
        context = Context()
        rclpy.init(context=context, domain_id=domain,
                   args=["--ros-args", "--params-file", str(path), *extra])
        try:
            node = EstimatorNode(context=context)
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
        assert node.runner.config.filter_states == expected
        assert "parameter states is now called filter_states" in capfd.readouterr().err
