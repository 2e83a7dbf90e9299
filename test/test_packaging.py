"""Every console script setup.py declares points at a callable that exists."""

import importlib
import re
from pathlib import Path

SETUP = Path(__file__).resolve().parents[1] / "setup.py"


def test_console_scripts_resolve():
    entries = re.findall(r'"([\w-]+) = ([\w.]+):(\w+)"', SETUP.read_text())
    assert {name for name, _, _ in entries} >= {"estimator", "replay", "process_bag", "record_sim"}
    for name, module, function in entries:
        assert callable(getattr(importlib.import_module(module), function)), name


def _data_files() -> dict[str, list[str]]:
    """setup.py's data_files as setuptools would get them (setup() captured, run from the root)."""
    import os
    from unittest import mock

    captured = {}
    cwd = os.getcwd()
    os.chdir(SETUP.parent)
    try:
        with mock.patch("setuptools.setup", lambda **kwargs: captured.update(kwargs)):
            exec(compile(SETUP.read_text(), str(SETUP), "exec"), {"__name__": "__main__"})
    finally:
        os.chdir(cwd)
    return dict(captured["data_files"])


def test_the_rviz_configuration_is_yaml_installed_and_shows_the_estimators_output():
    """rviz/sins_ukf.rviz (docs/ros.md): installed under share/sins_ukf_ros/rviz, RViz's YAML, its
    fixed frame the estimator's default world frame, a TF display and the odometry's track."""
    import yaml

    from sins_ukf_ros.params import NodeOptions

    assert _data_files()["share/sins_ukf_ros/rviz"] == ["rviz/sins_ukf.rviz"]
    config = yaml.safe_load((SETUP.parent / "rviz" / "sins_ukf.rviz").read_text())
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == NodeOptions().world_frame
    displays = {d["Class"]: d for d in manager["Displays"] if d["Enabled"]}
    assert displays["rviz_default_plugins/TF"]["Value"] is True
    track = displays["rviz_default_plugins/Odometry"]
    assert track["Topic"]["Value"] == "/odometry/filtered" and track["Keep"] >= 1000
    assert track["Topic"]["Reliability Policy"] == "Reliable"  # the estimator's publishers are reliable
    assert {panel["Class"] for panel in config["Panels"]} >= {"rviz_common/Displays", "rviz_common/Views"}
