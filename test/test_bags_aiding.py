"""process_bag with aiding: a simulated bag (IMU 100 Hz, GNSS fixes 10 Hz, wheel odometry 50 Hz from
``record()``, the replay node's simulator) through the node's runner methods, in one process and two;
``--drop`` outages; the truth kinds (world, ECEF, geodetic, a local frame) and a refused one; the
node's optional outputs and the TUM files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from bag_helpers import IMU, ODOM, read_bag, typestore, write_bag
from param_helpers import estimator_params_with
from rosbags.convert.converter import default_message
from rosbags.highlevel import AnyReader

from sins_ukf_core import earth
from sins_ukf_core import quaternion as quat
from sins_ukf_ros import conversions as cv
from sins_ukf_ros.bags.files import tum_paths
from sins_ukf_ros.bags.io import NAVSATFIX_TYPE, TF_TYPE, BagError
from sins_ukf_ros.bags.process import process
from sins_ukf_ros.bags.record import record

ROOT = Path(__file__).resolve().parents[1]
DURATION_S = 20.0
ORIGIN = (55.0, 37.0, 200.0)  # params/replay.yaml's trajectory start = params/estimator.yaml's origin


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The simulated bag and parameter files: wheel odometry on, every optional output on."""
    directory = tmp_path_factory.mktemp("aiding")
    bag = directory / "sim"
    record(bag, ROOT / "params" / "replay.yaml", "sqlite3",
           {"duration_s": DURATION_S, "output_rate_hz": 100.0, "publish_fix": True,
            "publish_wheel_odometry": True})
    return {"bag": bag, "dir": directory,
            "fused": estimator_params_with(directory, "fused.yaml", use_wheel_odometry=True,
                                           publish_navsatfix=True, publish_ecef_odometry=True,
                                           publish_tf=True),
            "imu_only": estimator_params_with(directory, "imu_only.yaml", use_fix=False)}


def _messages(path: Path) -> list[tuple[str, int, bytes]]:
    with AnyReader([path]) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def test_fusion_bounds_the_error_and_writes_what_the_node_publishes(sim: dict[str, Path]) -> None:
    out, tum = sim["dir"] / "fused_out", sim["dir"] / "run.tum"
    summary = process(sim["bag"], "/imu/data", sim["fused"], out, truth_topic="/ground_truth/odometry",
                      quiet=True, tum=tum)
    assert summary.aiding_inputs["fix"]["received"] == 200 and summary.aiding_sensors["gnss_position"][
        "applied"] == 200
    assert summary.aiding_sensors["wheel_velocity"]["applied"] == 1000
    unaided = process(sim["bag"], "/imu/data", sim["imu_only"], sim["dir"] / "unaided", quiet=True,
                      truth_topic="/ground_truth/odometry")
    assert unaided.aiding_topics == {} and unaided.aiding_sensors == {}
    fused_rmse = math.sqrt(np.mean(np.sum(np.array(summary.errors_m) ** 2, axis=1)))
    unaided_rmse = math.sqrt(np.mean(np.sum(np.array(unaided.errors_m) ** 2, axis=1)))
    # the fixes' noise is 1.5 m horizontal, 3 m vertical: the fused error stays at that level, where
    # the unaided one has drifted several times further
    assert fused_rmse < 2.0 and unaided_rmse > 3 * fused_rmse, (fused_rmse, unaided_rmse)
    assert "aiding:     fix /fix: received 200; applied 200" in summary.text()
    bag = read_bag(out)
    types = bag.pop("__types__")
    assert types == {"/imu/data": IMU, "/fix": NAVSATFIX_TYPE, "/wheel/odometry": ODOM,
                     "/odometry/filtered": ODOM, "/odometry/ecef": ODOM, "/fix/filtered": NAVSATFIX_TYPE,
                     "/tf": TF_TYPE,
                     "/ground_truth/odometry": ODOM, "/odometry/error": ODOM}
    odometry = bag["/odometry/filtered"]
    assert len(odometry) == len(bag["/tf"]) == len(bag["/fix/filtered"]) == len(bag["/odometry/ecef"]) == 2001
    for (t_o, o), (t_tf, tf), (_, fix), (_, ecef) in zip(odometry, bag["/tf"], bag["/fix/filtered"],
                                                           bag["/odometry/ecef"], strict=True):
        transform = tf.transforms[0]
        assert t_o == t_tf and transform.header.stamp == o.header.stamp == fix.header.stamp
        assert (transform.header.frame_id, transform.child_frame_id, ecef.header.frame_id) == (
            "odom", "base_link", "earth")
        p = o.pose.pose.position
        assert (transform.transform.translation.x, transform.transform.translation.y) == (p.x, p.y)
    # the last estimate's geodetic position, three ways
    last = odometry[-1][1].pose.pose.position
    lat, lon, h = ORIGIN
    r_e = earth.geodetic_to_ecef(math.radians(lat), math.radians(lon), h) + earth.dcm_ecef_from_enu(
        math.radians(lat), math.radians(lon)) @ np.array([last.x, last.y, last.z])
    ecef = bag["/odometry/ecef"][-1][1].pose.pose.position
    np.testing.assert_allclose([ecef.x, ecef.y, ecef.z], r_e, atol=1e-3)
    lla = earth.ecef_to_geodetic(r_e)
    fix = bag["/fix/filtered"][-1][1]
    np.testing.assert_allclose([fix.latitude, fix.longitude, fix.altitude],
                               [math.degrees(lla[0]), math.degrees(lla[1]), lla[2]], atol=1e-7)
    _check_tum(tum, odometry, bag["/odometry/error"], summary)


def _check_tum(tum: Path, odometry: list, errors: list, summary: object) -> None:
    estimate_file, truth_file = tum_paths(tum)
    assert truth_file.name == "run_truth.tum"
    estimate = np.loadtxt(estimate_file)
    truth = np.loadtxt(truth_file)
    assert estimate.shape == (len(odometry), 8) and truth.shape == (len(errors), 8)
    o = odometry[-1][1]
    p, q = o.pose.pose.position, o.pose.pose.orientation
    stamp_s = cv.stamp_to_nanoseconds(o.header.stamp) * 1e-9
    np.testing.assert_allclose(estimate[-1], [stamp_s, p.x, p.y, p.z, q.x, q.y, q.z, q.w], rtol=0, atol=1e-6)
    # the truth file is the truth compared: estimate - truth = the error message's position
    e = errors[-1][1].pose.pose.position
    np.testing.assert_allclose(estimate[-1, 1:4] - truth[-1, 1:4], [e.x, e.y, e.z], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(truth[:, 4:8], axis=1), 1.0, atol=1e-9)


def test_pipelined_equals_one_process_with_aiding(sim: dict[str, Path],
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """The aiding messages reach the worker process in order with the IMU: the same bag, CSV and
    counts whether the filter steps here or in a second process."""
    from sins_ukf_ros.bags import pipeline

    monkeypatch.setattr(pipeline, "PIPELINE_MIN_MESSAGES", 0)
    outputs, summaries, csvs = [], [], []
    for name, pipelined in (("one", False), ("two", True)):
        out = sim["dir"] / f"pipe_{name}"
        summaries.append(process(sim["bag"], "/imu/data", sim["fused"], out, quiet=True,
                                 pipelined=pipelined, truth_topic="/ground_truth/odometry",
                                 csv=sim["dir"] / f"{name}.csv",
                                 drops=[("/fix", 5.0, 8.0)]))
        outputs.append(_messages(out))
        csvs.append((sim["dir"] / f"{name}.csv").read_bytes())
    assert outputs[0] == outputs[1] and csvs[0] == csvs[1]
    one, two = summaries
    assert (one.aiding_inputs, one.aiding_sensors, one.withheld, one.status, one.final_lla_deg) == (
        two.aiding_inputs, two.aiding_sensors, two.withheld, two.status, two.final_lla_deg)
    assert one.aiding_sensors["gnss_position"]["applied"] == 200 - 30


def test_drop_makes_an_outage(sim: dict[str, Path]) -> None:
    full = process(sim["bag"], "/imu/data", sim["fused"], sim["dir"] / "full", quiet=True,
                   truth_topic="/ground_truth/odometry", plots=sim["dir"] / "plots")
    gap = process(sim["bag"], "/imu/data", sim["fused"], sim["dir"] / "gap", quiet=True,
                  truth_topic="/ground_truth/odometry",
                  drops=[("/fix", 5.0, 15.0), ("/wheel/odometry", 5.0, 15.0)])
    assert gap.withheld == {"/fix": 100, "/wheel/odometry": 500}
    assert gap.aiding_inputs["fix"]["received"] == 100
    assert gap.aiding_sensors["gnss_position"]["applied"] == 100
    assert len(read_bag(sim["dir"] / "gap")["/fix"]) == 100  # withheld: not in the output either
    # the estimate drifts unaided through the gap and its sigma says so
    t = (np.array(gap.error_receive_ns) - gap.start_ns) * 1e-9
    k = int(np.nonzero(t < 15.0)[0][-1])
    e_gap, e_full = (np.linalg.norm(np.array(s.errors_m)[k, :2]) for s in (gap, full))
    s_gap, s_full = (np.array(s.sigmas_m)[k, 0] for s in (gap, full))
    assert e_gap > 2 * e_full and s_gap > 3 * s_full
    assert "outage:     /fix 5-15 s: at its end" in gap.text()
    assert sorted(p.name for p in (sim["dir"] / "plots").iterdir()) == [
        "innovations.png", "position_error.png", "trajectory_enu.png"]


def _truth_variants(sim: dict[str, Path]) -> Path:
    """The simulated bag with its truth also as ECEF Odometry, as NavSatFix, in a local 'vicon'
    frame (offset) and in 'map' (not a frame a truth may have), and its fixes on /gps/fix."""
    lat, lon, h = (math.radians(ORIGIN[0]), math.radians(ORIGIN[1]), ORIGIN[2])
    r0, c_en = earth.geodetic_to_ecef(lat, lon, h), earth.dcm_ecef_from_enu(lat, lon)
    q_en = quat.from_dcm(c_en)
    ts = typestore("sqlite3")
    topics: dict[str, tuple[str, list]] = {name: (kind, []) for name, kind in (
        ("/imu/data", IMU), ("/gps/fix", NAVSATFIX_TYPE), ("/truth/earth", ODOM),
        ("/truth/fix", NAVSATFIX_TYPE), ("/truth/vicon", ODOM), ("/truth/map", ODOM),
        ("/ground_truth/odometry", ODOM))}
    with AnyReader([sim["bag"]]) as reader:
        for conn, t_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            name = {"/fix": "/gps/fix"}.get(conn.topic, conn.topic)
            if name in topics:
                topics[name][1].append((t_ns, msg))
            if conn.topic != "/ground_truth/odometry":
                continue
            values = cv.odometry_from_msg(msg)
            r_e = r0 + c_en @ values["position"]
            sec, nsec = cv.nanoseconds_to_stamp(int(values["stamp_ns"]))
            fields = cv.truth_odometry_fields(r_e, quat.multiply(q_en, values["q"]), values["linear"],
                                              values["angular"])
            topics["/truth/earth"][1].append((t_ns, cv.fill_odometry(default_message(ts, ODOM), fields, sec,
                                                                      nsec, "earth", "base_link")))
            g = earth.ecef_to_geodetic(r_e)
            fix = default_message(ts, NAVSATFIX_TYPE)
            fix.latitude, fix.longitude, fix.altitude = math.degrees(g[0]), math.degrees(g[1]), float(g[2])
            cv.set_stamp(fix.header.stamp, sec, nsec)
            topics["/truth/fix"][1].append((t_ns, fix))
            for frame, offset in (("vicon", (100.0, -50.0, 3.0)), ("map", (0.0, 0.0, 0.0))):
                local = cv.truth_odometry_fields(values["position"] + offset, (1, 0, 0, 0), (0, 0, 0),
                                                 (0, 0, 0))
                topics[f"/truth/{frame}"][1].append(
                    (t_ns, cv.fill_odometry(default_message(ts, ODOM), local, sec, nsec, frame, "base_link")))
    return write_bag(sim["dir"] / "variants", "sqlite3", topics)


def test_truth_kinds_give_the_same_error(sim: dict[str, Path]) -> None:
    """The same truth as world-frame Odometry, ECEF Odometry, NavSatFix and a local frame gives the
    same position errors (the local one after its origin is put on the first estimate); another
    frame is refused; the fixes are found on the topic --fix-topic names."""
    src = _truth_variants(sim)
    errors = {}
    for topic, local in (("/ground_truth/odometry", None), ("/truth/earth", None), ("/truth/fix", None),
                         ("/truth/vicon", "vicon")):
        summary = process(src, "/imu/data", sim["fused"], sim["dir"] / f"kind{len(errors)}", quiet=True,
                          truth_topic=topic, truth_local_frame=local, topics={"fix": "/gps/fix"})
        assert summary.aiding_sensors["gnss_position"]["applied"] == 200
        errors[topic] = np.array(summary.errors_m)
        kinds = {"/truth/earth": "earth", "/truth/fix": "geodetic", "/truth/vicon": "local"}
        assert summary.truth_kind == kinds.get(topic, "world")
        # a local truth's errors say how they differ from a recipe error (the foot trials')
        assert ("bench/score_pyshoe.py" in summary.text()) is (topic == "/truth/vicon")
    world = errors["/ground_truth/odometry"]
    np.testing.assert_allclose(errors["/truth/earth"], world, atol=1e-6)
    np.testing.assert_allclose(errors["/truth/fix"], world, atol=1e-3)  # through geodetic and back
    np.testing.assert_allclose(errors["/truth/vicon"], world - world[0], atol=1e-6)
    error_msg = read_bag(sim["dir"] / "kind2")["/odometry/error"][-1][1]
    assert math.isnan(error_msg.pose.pose.orientation.w) and math.isnan(error_msg.twist.twist.linear.x)
    with pytest.raises(BagError, match=r"^--truth-topic /truth/map: its poses are in frame\(s\) 'map'; "
                                       r"a truth must be in one frame"):
        process(src, "/imu/data", sim["fused"], sim["dir"] / "refused", quiet=True,
                truth_topic="/truth/map")
    with pytest.raises(BagError, match="vicon"):  # a local frame only when named
        process(src, "/imu/data", sim["fused"], sim["dir"] / "refused", quiet=True,
                truth_topic="/truth/vicon")
    assert not (sim["dir"] / "refused").exists()


def test_topic_options_are_checked(sim: dict[str, Path]) -> None:
    def run(params: str = "fused", **options: object) -> object:
        return process(sim["bag"], "/imu/data", sim[params], sim["dir"] / "x", quiet=True, **options)

    with pytest.raises(BagError, match="--wheel-topic /wheel/odometry: use_wheel_odometry is false"):
        run("imu_only", topics={"wheel_odometry": "/wheel/odometry"})
    with pytest.raises(BagError, match="topic /gps/fix is not in the bag"):
        run(topics={"fix": "/gps/fix"})
    with pytest.raises(BagError, match="--drop /gps:1-2: /gps is not a topic being fused"):
        run(drops=[("/gps", 1.0, 2.0)])
    with pytest.raises(BagError, match="0 <= START < END"):
        run(drops=[("/fix", 3.0, 2.0)])
    summary = run("imu_only")
    assert "aiding:" not in summary.text() and summary.aiding_topics == {}
