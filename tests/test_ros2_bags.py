"""ROS 2 bags (rdsr.logs.read_rosbag2, rdsr estimate --ros-*): MCAP files written by the
official mcap-ros2-support writer and rosbag2 folders (metadata.yaml beside the MCAP
storage) written by rosbags, with Float64MultiArray and JointState topics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rdsr
from rdsr import cli
from rdsr.batch import estimate_log
from rdsr.logs import LogData, LogError, read_all, read_mcap_estimates, read_rosbag2

pytest.importorskip("mcap_ros2")
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer as Ros2Writer

from synthetic_logs import synthetic_log
from test_logs import FLOAT64_MULTIARRAY

#: sensor_msgs/msg/JointState with its dependencies, as ROS 2 stores it (ros2msg).
JOINT_STATE = """\
std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort

================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id

================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
STRING = "string data\n"
T0_NS = 1_765_778_400_000_000_000  # 2025-12-15T06:00:00Z
DT_NS = 10_000_000


def _joint_msg(ns: int, names: list[str], positions: list[float]) -> dict:
    return {
        "header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": ""},
        "name": names,
        "position": positions,
        "velocity": [],
        "effort": [],
    }


def _array_msg(values: list[float]) -> dict:
    return {"layout": {"dim": [], "data_offset": 0}, "data": values}


def _write_bag(path: Path, data: LogData, order: np.random.Generator | None = None) -> None:
    """Actuators as JointState on /joint_states (shuffled joint order per message when
    ``order`` is given), sensors as Float64MultiArray on /stretch, one log_time per row."""
    names = list(data.schema.actuator_names)
    with open(path, "wb") as f:
        w = Ros2Writer(f, compression=CompressionType.ZSTD)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        fa = w.register_msgdef("std_msgs/msg/Float64MultiArray", FLOAT64_MULTIARRAY)
        for i in range(len(data)):
            ns = T0_NS + i * DT_NS
            perm = np.arange(len(names)) if order is None else order.permutation(len(names))
            msg = _joint_msg(
                ns, [names[k] for k in perm], [float(data.actuators[i, k]) for k in perm]
            )
            w.write_message("/joint_states", js, msg, log_time=ns, publish_time=ns)
            w.write_message("/stretch", fa, _array_msg(data.sensors[i].tolist()), log_time=ns)
        w.finish()


@pytest.fixture(scope="module")
def log() -> tuple[rdsr.Model, LogData, object]:
    model = rdsr.Model.paper()
    data, cal = synthetic_log(model, 8)
    return model, data, cal


def test_joint_state_bag_matches_joints_by_name(tmp_path: Path, log) -> None:  # type: ignore[no-untyped-def]
    model, data, _ = log
    path = tmp_path / "bag.mcap"
    _write_bag(path, data, order=np.random.default_rng(3))
    got = read_all(read_rosbag2(path, model, "/joint_states", "/stretch", chunk_rows=3))
    assert len(got) == len(data)
    np.testing.assert_array_equal(got.actuators, data.actuators)  # exact: reordered by name
    np.testing.assert_array_equal(got.sensors, data.sensors)
    np.testing.assert_array_equal(got.t, (T0_NS + np.arange(len(data)) * DT_NS) * 1e-9)


def test_joint_names_option_maps_robot_names_to_joints(tmp_path: Path, log) -> None:  # type: ignore[no-untyped-def]
    model, data, _ = log
    path = tmp_path / "renamed.mcap"
    joints = {n: f"rod_joint_{k}" for k, n in enumerate(model.actuator_names)}
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        fa = w.register_msgdef("std_msgs/msg/Float64MultiArray", FLOAT64_MULTIARRAY)
        names = [joints[n] for n in model.actuator_names][::-1]
        w.write_message("/j", js, _joint_msg(T0_NS, names, data.actuators[0][::-1].tolist()), T0_NS)
        w.write_message("/s", fa, _array_msg(data.sensors[0].tolist()), log_time=T0_NS)
        w.finish()
    got = read_all(read_rosbag2(path, model, "/j", "/s", joint_names=joints))
    np.testing.assert_array_equal(got.actuators[0], data.actuators[0])
    with pytest.raises(LogError, match=r"/j .*field name: unknown joint name 'rod_joint_5'"):
        read_all(read_rosbag2(path, model, "/j", "/s"))


def _rosbags_folder(path: Path, data: LogData, model: rdsr.Model) -> None:
    """A real rosbag2 folder (metadata.yaml + MCAP storage) written by rosbags."""
    rosbag2 = pytest.importorskip("rosbags.rosbag2")
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Array = store.types["std_msgs/msg/Float64MultiArray"]
    Layout = store.types["std_msgs/msg/MultiArrayLayout"]
    with rosbag2.Writer(path, version=8, storage_plugin=rosbag2.StoragePlugin.MCAP) as w:
        cj = w.add_connection("/joint_states", JointState.__msgtype__, typestore=store)
        cs = w.add_connection("/stretch", Array.__msgtype__, typestore=store)
        for i in range(len(data)):
            ns = T0_NS + i * DT_NS
            head = Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="")
            js = JointState(
                header=head,
                name=list(model.actuator_names),
                position=np.asarray(data.actuators[i], dtype=np.float64),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            arr = Array(layout=Layout(dim=[], data_offset=0), data=data.sensors[i].copy())
            w.write(cj, ns, store.serialize_cdr(js, JointState.__msgtype__))
            w.write(cs, ns, store.serialize_cdr(arr, Array.__msgtype__))


def test_rosbag2_folder_written_by_rosbags(tmp_path: Path, log) -> None:  # type: ignore[no-untyped-def]
    model, data, _ = log
    bag = tmp_path / "bag"
    _rosbags_folder(bag, data, model)
    meta = (bag / "metadata.yaml").read_text()
    assert "storage_identifier: mcap" in meta and "sensor_msgs/msg/JointState" in meta
    got = read_all(read_rosbag2(bag, model, "/joint_states", "/stretch"))
    np.testing.assert_array_equal(got.actuators, data.actuators)
    np.testing.assert_array_equal(got.sensors, data.sensors)
    assert len(got) == len(data)


def _split_bag(folder: Path, data: LogData, storage: str = "mcap") -> None:
    """A bag split in two MCAP files (mcap-ros2-support writer) and its metadata.yaml, in
    the rosbag2 metadata format (version 5 keys, as `ros2 bag record --max-bag-size`)."""
    folder.mkdir()
    half = len(data) // 2
    files = []
    for part, rows in enumerate((range(half), range(half, len(data)))):
        name = f"bag_{part}.mcap"
        files.append(name)
        with open(folder / name, "wb") as f:
            w = Ros2Writer(f)
            js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
            fa = w.register_msgdef("std_msgs/msg/Float64MultiArray", FLOAT64_MULTIARRAY)
            for i in rows:
                ns = T0_NS + i * DT_NS
                names = list(data.schema.actuator_names)
                w.write_message("/js", js, _joint_msg(ns, names, data.actuators[i].tolist()), ns)
                w.write_message("/s", fa, _array_msg(data.sensors[i].tolist()), log_time=ns)
            w.finish()
    n = len(data)
    topics = "".join(
        f"""    - topic_metadata:
        name: {tp}
        type: {ty}
        serialization_format: cdr
        offered_qos_profiles: ""
      message_count: {n}
"""
        for tp, ty in (
            ("/js", "sensor_msgs/msg/JointState"),
            ("/s", "std_msgs/msg/Float64MultiArray"),
        )
    )
    (folder / "metadata.yaml").write_text(
        f"""rosbag2_bagfile_information:
  version: 5
  storage_identifier: {storage}
  duration:
    nanoseconds: {(n - 1) * DT_NS}
  starting_time:
    nanoseconds_since_epoch: {T0_NS}
  message_count: {2 * n}
  topics_with_message_count:
{topics}  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - {files[0]}
    - {files[1]}
  files:
    - path: {files[0]}
      starting_time:
        nanoseconds_since_epoch: {T0_NS}
      duration:
        nanoseconds: {(half - 1) * DT_NS}
      message_count: {2 * half}
    - path: {files[1]}
      starting_time:
        nanoseconds_since_epoch: {T0_NS + half * DT_NS}
      duration:
        nanoseconds: {(n - half - 1) * DT_NS}
      message_count: {2 * (n - half)}
"""
    )


def test_split_bag_folder_reads_its_files_in_order(tmp_path: Path, log) -> None:  # type: ignore[no-untyped-def]
    model, data, _ = log
    _split_bag(tmp_path / "split", data)
    got = read_all(read_rosbag2(tmp_path / "split", model, "/js", "/s", chunk_rows=3))
    np.testing.assert_array_equal(got.actuators, data.actuators)
    np.testing.assert_array_equal(got.sensors, data.sensors)
    _split_bag(tmp_path / "sqlite", data, storage="sqlite3")
    with pytest.raises(LogError, match=r"metadata.yaml: storage_identifier 'sqlite3'"):
        read_rosbag2(tmp_path / "sqlite", model, "/js", "/s")
    (tmp_path / "split" / "bag_1.mcap").unlink()
    with pytest.raises(LogError, match=r"relative_file_paths: 'bag_1.mcap' is not in the bag"):
        read_rosbag2(tmp_path / "split", model, "/js", "/s")


def test_bad_bags_name_topic_field_and_value(tmp_path: Path, log) -> None:  # type: ignore[no-untyped-def]
    model, data, _ = log
    path = tmp_path / "bad.mcap"
    names = list(model.actuator_names)
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        fa = w.register_msgdef("std_msgs/msg/Float64MultiArray", FLOAT64_MULTIARRAY)
        st = w.register_msgdef("std_msgs/msg/String", STRING)
        pos = data.actuators[0].tolist()
        w.write_message("/js", js, _joint_msg(T0_NS, names, pos), T0_NS)
        w.write_message("/s", fa, _array_msg(data.sensors[0].tolist()), log_time=T0_NS)
        w.write_message("/text", st, {"data": "hello"}, log_time=T0_NS)
        w.write_message("/js_short", js, _joint_msg(T0_NS, names, pos[:5]), T0_NS)
        w.write_message("/js_extra", js, _joint_msg(T0_NS, [*names, "gripper"], [*pos, 0]), T0_NS)
        w.write_message("/js_missing", js, _joint_msg(T0_NS, names[:5], pos[:5]), T0_NS)
        w.write_message("/s17", fa, _array_msg(data.sensors[0, :17].tolist()), log_time=T0_NS)
        w.finish()
    with pytest.raises(LogError, match=r"topics \['/sensors'\] are not in the log"):
        read_rosbag2(path, model, "/js", "/sensors")
    with pytest.raises(
        LogError, match=r"topic /text has type 'std_msgs/msg/String'; expected std_msgs/msg/"
    ):
        read_rosbag2(path, model, "/text", "/s")
    with pytest.raises(LogError, match=r"on /js_short .*field position has 5 values for 6"):
        read_all(read_rosbag2(path, model, "/js_short", "/s"))
    with pytest.raises(LogError, match=r"on /js_extra .*unknown joint name 'gripper'"):
        read_all(read_rosbag2(path, model, "/js_extra", "/s"))
    with pytest.raises(LogError, match=r"on /js_missing .*field name: no joint \['rod6'\]"):
        read_all(read_rosbag2(path, model, "/js_missing", "/s"))
    with pytest.raises(LogError, match=r"on /s17 .*field data: 17 values, expected 18"):
        read_all(read_rosbag2(path, model, "/js", "/s17"))
    with pytest.raises(LogError, match=r"without metadata.yaml is not a rosbag2"):
        read_rosbag2(tmp_path, model, "/js", "/s")
    with pytest.raises(ValueError, match=r"joint_names: \['gripper'\] are not actuators"):
        read_rosbag2(path, model, "/js", "/s", joint_names={"gripper": "g"})


def test_estimate_a_bag_with_the_cli_and_the_batch_api(tmp_path: Path, log) -> None:  # type: ignore[no-untyped-def]
    """The simulated tip forces come back from a JointState bag (noise-free data: the
    estimate is exact up to the solver tolerance, 1e-5 N as in test_batch), and the MCAP
    estimate's log times are the bag's."""
    model, data, cal = log
    path = tmp_path / "bag.mcap"
    _write_bag(path, data, order=np.random.default_rng(8))
    reader = read_rosbag2(path, model, "/joint_states", "/stretch")
    summary = estimate_log(model, reader, tmp_path / "est.mcap", calibration=cal)
    assert summary.rows == len(data) and summary.failures == 0
    est = read_mcap_estimates(tmp_path / "est.mcap")
    got = np.stack([est[f"f{c}_tip"] for c in "xyz"], axis=1)
    assert np.max(np.abs(got - data.forces[:, 0])) < 1e-5
    np.testing.assert_array_equal(est.t, (T0_NS + np.arange(len(data)) * DT_NS) * 1e-9)
    # The same through the CLI (the paper robot's own calibration table, R0 = 100 ohm).
    code = cli.main(
        [
            "estimate",
            "--log",
            str(path),
            "--out",
            str(tmp_path / "cli.csv"),
            "--r0",
            "100",
            "--ros-actuators",
            "/joint_states",
            "--ros-sensors",
            "/stretch",
            "--quiet",
        ]
    )
    assert code == 0
    rows = (tmp_path / "cli.csv").read_text().splitlines()
    assert len(rows) == 1 + len(data)
    assert cli.main(["estimate", "--log", str(tmp_path), "--out", str(tmp_path / "x.csv")]) == 2
