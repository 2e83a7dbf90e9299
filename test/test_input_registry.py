"""The input registry (:mod:`sins_ukf_ros.inputs`): every input kind declared once, and what
iterates over it (the runner, process_bag, the node's parameters) finding each of them there.

The move onto the registry changed no number: the answers of the runner over the first 1500 messages
of the two shipped recordings (IMU, wheel odometry and the IMU's orientation on the Jackal; IMU, fixes
and wheel speeds on the comma2k19 car) are digested bit for bit and compared with the digests the code
before the registry gave (commit a4c85e8, this same function run against that tree).
"""

from __future__ import annotations

import hashlib
import itertools
import struct
from pathlib import Path

import pytest

from sins_ukf_ros import inputs
from sins_ukf_ros.bags.io import IMU_TYPE, InputBag
from sins_ukf_ros.bags.pipeline import inputs as bag_inputs
from sins_ukf_ros.bags.pipeline import step_inputs
from sins_ukf_ros.bags.process import aiding_topics
from sins_ukf_ros.bags.setup import load_node_setup
from sins_ukf_ros.params import NodeOptions
from sins_ukf_ros.process_bag import build_parser
from sins_ukf_ros.runner import EstimatorRunner, ProcessResult

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"  # shared/ stands beside the repository (test_bags.py)
BEFORE_THE_REGISTRY = {
    "jackal": "5406bcd9beb5b39d1905ac593fbe50efb1ed8da92ad64be959ee76f14f739d72",
    "comma2k19": "bc90b410e81df74bccbdd6f5757bbd3c23e2e244a963e6f5e3163fa38c617216",
}
RECORDINGS = {
    "jackal": (DATA / "robot_localization_test2.bag", ROOT / "params" / "jackal_bag.yaml",
               {"wheel_odometry": "/jackal_velocity_controller/odom"}),
    "comma2k19": (DATA / "comma2k19_ex1", ROOT / "params" / "car_comma2k19.yaml", {}),
}


def _digest(bag_path: Path, params: Path, topics: dict[str, str], n: int) -> str:
    """SHA-256 over the runner's answers to the first ``n`` messages of a bag (IMU and aiding, in
    the bag's receive order): each status and reason, each snapshot's ``x`` and ``P`` bytes, each
    aiding result's normalised innovation bytes."""
    setup = load_node_setup(params)
    runner = EstimatorRunner(setup.config, setup.options, defer_output=True)
    h = hashlib.sha256()
    with InputBag(bag_path) as bag:
        imu = bag.topic("/imu/data", (IMU_TYPE,))
        aiding, _ = aiding_topics(bag, setup, topics)
        chunk = list(itertools.islice(bag_inputs(bag, imu, aiding, setup), n))
        answers = step_inputs(runner, [x if not isinstance(x, tuple) else x[3] for x in chunk])
    for answer in answers:
        if isinstance(answer, ProcessResult):
            h.update(f"{answer.status}{answer.reason}".encode())
            if answer.snapshot is not None:
                h.update(answer.snapshot.x.tobytes() + answer.snapshot.p.tobytes())
        else:
            r = answer.result
            h.update(f"{r.status}{r.reason}{r.origin}".encode())
            innovation = r.normalised_innovation
            h.update(struct.pack("d", innovation if innovation is not None else -1.0))
    return h.hexdigest()


@pytest.mark.parametrize("name", sorted(RECORDINGS))
def test_the_registry_changed_no_number_on_the_shipped_recordings(name: str) -> None:
    bag_path, params, topics = RECORDINGS[name]
    if not bag_path.exists():
        pytest.skip(f"{bag_path} not here")
    assert _digest(bag_path, params, topics, 1500) == BEFORE_THE_REGISTRY[name]


def test_the_built_in_kinds_and_what_each_declares() -> None:
    kinds = inputs.kinds()
    assert list(kinds)[:4] == ["fix", "gnss_velocity", "wheel_odometry", "imu_orientation"]
    assert {k.name: k.sensor for k in kinds.values()}.items() >= {
        "fix": "gnss_position", "gnss_velocity": "gnss_velocity", "wheel_odometry": "wheel_velocity",
        "imu_orientation": "heading"}.items()
    options = NodeOptions.specs()
    flags = {a.dest: a.option_strings for a in build_parser()._actions}
    for kind in (kinds[n] for n in ("fix", "gnss_velocity", "wheel_odometry", "imu_orientation")):
        assert kind.enable_parameter in options  # the node parameter that turns it on
        if kind.topic is not None:
            assert kind.qos_parameter in options and kind.msgtype.count("/msg/") == 1
            assert flags[f"topic_of_{kind.name}"] == [kind.flag]  # process_bag's flag, from the kind
            assert kind.simulate is not None and kind.fill is not None  # the replay node's simulator


def test_register_refuses_a_name_taken_and_a_topic_without_a_type() -> None:
    fix = inputs.kind("fix")
    with pytest.raises(ValueError, match="registered already"):
        inputs.register(fix)
    with pytest.raises(ValueError, match="needs a message type"):
        inputs.register(inputs.InputKind("no_type", "x", fix.process, topic="somewhere"))
    with pytest.raises(KeyError, match="unknown input kind 'nothing'"):
        inputs.kind("nothing")


def test_instances_follow_the_single_input_parameters() -> None:
    """Today's parameters map onto one instance per kind, named as the kind, on where ``use_<kind>``."""
    got = inputs.instances(NodeOptions(use_fix=False, use_wheel_odometry=True, wheel_odometry_qos="reliable"))
    assert not got["fix"].enabled and got["wheel_odometry"].enabled and not got["gnss_velocity"].enabled
    assert (got["wheel_odometry"].topic, got["wheel_odometry"].qos) == ("wheel/odometry", "reliable")
    assert got["imu_orientation"].topic is None
