"""rdsr.logs: CSV and MCAP logs, one chunked reader, and bad input.

References: the layout documented in rdsr/logs/__init__.py (package doc); exactness means bitwise
equal float arrays after a write/read round trip (floats are written with repr, the
shortest string that parses back to the same double).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import rdsr
from rdsr import logs
from rdsr.calibration import Calibration
from rdsr.logs import LogData, LogError, LogSchema, RowStatus
from rdsr.logs.csv_log import metadata_path

pytest.importorskip("mcap")
pytest.importorskip("mcap_ros2")

from mcap.writer import CompressionType
from mcap_ros2.writer import Writer as Ros2Writer

ROBOTS = Path(rdsr.__file__).parent / "robots"

#: std_msgs/msg/Float64MultiArray with its dependencies, as ROS 2 stores it (ros2msg).
FLOAT64_MULTIARRAY = """\
# Please look at the MultiArrayLayout message definition for
# documentation on all multiarrays.

MultiArrayLayout  layout        # specification of data layout
float64[]         data          # array of data

================================================================================
MSG: std_msgs/MultiArrayLayout
MultiArrayDimension[] dim # Array of dimension properties
uint32 data_offset        # padding bytes at front of data

================================================================================
MSG: std_msgs/MultiArrayDimension
string label   # label of given dimension
uint32 size    # size of given dimension (in type units)
uint32 stride  # stride of given dimension
"""


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype=np.float64).tobytes()


def assert_same(a: LogData, b: LogData) -> None:
    """Bitwise equal values (NaN included) and equal schemas."""
    assert a.schema == b.schema
    assert a.columns().shape == b.columns().shape
    assert _bits(a.columns()) == _bits(b.columns())


@pytest.fixture()
def schema(paper: rdsr.Model) -> LogSchema:
    return LogSchema.from_robot(paper, force_points=("tip", "0.169"))


@pytest.fixture()
def data(schema: LogSchema, paper: rdsr.Model) -> LogData:
    """53 rows of full-precision random values with a few missing readings."""
    rng = np.random.default_rng(11)
    n = 53
    t = np.cumsum(rng.uniform(1e-3, 2e-2, n))
    act = paper.actuator_nominal_lengths + rng.normal(0.0, 2e-3, (n, 6))
    sen = 100.0 * (1.0 + rng.normal(0.0, 0.02, (n, 18)))
    forces = rng.normal(0.0, 1.0, (n, 2, 3))
    sen[5, 2] = np.nan
    act[17, 0] = np.nan
    forces[30, 1, 2] = np.nan
    return LogData(schema, t, act, sen, forces)


# ------------------------------------------------------------ round trips ----


def test_csv_round_trip_is_exact(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    path = tmp_path / "log.csv"
    logs.write_csv(path, data)
    # Plain CSV (the header first); the declaration and the units in the metadata file.
    assert path.read_text().splitlines()[0] == ",".join(data.schema.columns)
    meta = json.loads(metadata_path(path).read_text())
    assert meta["url"] == "log.csv"
    assert {k: meta["rdsr"][k] for k in ("format", "actuators", "sensors", "robot")} == {
        "format": "rdsr-log v1",
        "actuators": "absolute",
        "sensors": "resistance",
        "robot": "rdsr_2module",
    }
    units = {c["name"]: c.get("schema:unitText") for c in meta["tableSchema"]["columns"]}
    assert list(units) == list(data.schema.columns)
    assert units["t"] == "s" and units["rod1"] == "m" and units["S1"] == "ohm"
    assert units["fx_tip"] == "N"
    back = logs.read_all(path, paper)
    assert_same(back, data)
    assert back.schema.force_points == ("tip", "0.169")
    # Missing readings are kept as NaN and flagged, not dropped.
    assert len(back) == 53
    assert back.status[5] == RowStatus.SENSOR_NAN
    assert back.status[17] == RowStatus.ACTUATOR_NAN
    assert back.status[30] == RowStatus.FORCE_NAN
    assert int(np.count_nonzero(back.complete)) == 50
    assert back.missing_columns(5) == ["S3"] and back.missing_columns(30) == ["fz_0.169"]


def test_mcap_round_trip_is_exact(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    path = tmp_path / "log.mcap"
    est = logs.EstimateLog(
        ("fx_tip", "fy_tip", "fz_tip"), data.t[::5].copy(), data.forces[::5, 0, :].copy()
    )
    logs.write_mcap(path, data, estimates=est)
    back = logs.read_all(path, paper)
    assert_same(back, data)
    est_back = logs.read_mcap_estimates(path)
    assert est_back.fields == est.fields
    assert _bits(est_back.t) == _bits(est.t) and _bits(est_back.values) == _bits(est.values)
    # The channels an MCAP viewer sees: JSON schemas, ns timestamps.
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == {
            "/rdsr/actuators",
            "/rdsr/sensors",
            "/rdsr/force_truth",
            "/rdsr/estimate",
        }
        assert summary.schemas[topics["/rdsr/sensors"].schema_id].encoding == "jsonschema"
        _, _, msg = next(reader.iter_messages(topics=["/rdsr/sensors"]))
        assert msg.log_time == round(data.t[0] * 1e9)
        assert json.loads(msg.data)["S1"] == data.sensors[0, 0]


@pytest.mark.parametrize("kind", ["csv", "mcap"])
@pytest.mark.parametrize("chunk_rows", [1, 7, 53, 100])
def test_chunks_equal_whole(
    tmp_path: Path, paper: rdsr.Model, data: LogData, kind: str, chunk_rows: int
) -> None:
    path = tmp_path / f"log.{kind}"
    (logs.write_csv if kind == "csv" else logs.write_mcap)(path, data)
    chunks = list(logs.read_log(path, paper, chunk_rows=chunk_rows))
    sizes = [len(c) for c in chunks]
    assert all(s == chunk_rows for s in sizes[:-1]) and 0 < sizes[-1] <= chunk_rows
    assert [c.first_row for c in chunks] == list(np.cumsum([0, *sizes[:-1]]))
    assert_same(LogData.concatenate(chunks), data)


def test_streaming_conversion_csv_to_mcap(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    logs.write_csv(tmp_path / "a.csv", data)
    logs.write_mcap(tmp_path / "a.mcap", logs.read_csv(tmp_path / "a.csv", paper, chunk_rows=10))
    assert_same(logs.read_all(tmp_path / "a.mcap", paper), data)


def test_empty_log(tmp_path: Path, paper: rdsr.Model, schema: LogSchema) -> None:
    for name, write in (("e.csv", logs.write_csv), ("e.mcap", logs.write_mcap)):
        write(tmp_path / name, LogData.empty(schema))
        back = logs.read_all(tmp_path / name, paper)
        assert len(back) == 0 and back.schema == schema


def test_declaration_and_overrides(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    path = tmp_path / "log.csv"
    logs.write_csv(path, data)
    reader = logs.read_csv(path, paper, actuators="length_change", sensors="strain")
    assert reader.schema.actuators == "length_change" and reader.schema.sensors == "strain"
    reader.close()
    (tmp_path / "plain.csv").write_text(path.read_text())  # no metadata file, no comment
    with pytest.raises(LogError, match="does not declare actuators="):
        logs.read_csv(tmp_path / "plain.csv", paper)
    back = logs.read_all(
        logs.read_csv(tmp_path / "plain.csv", paper, actuators="absolute", sensors="resistance")
    )
    assert_same(back, data)


def test_columns_in_any_order(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    cols = list(data.schema.columns)
    s = data.schema
    order = [*s.sensor_names[::-1], *s.force_columns, "t", *s.actuator_names[::-1]]
    values = data.columns()[:, [cols.index(c) for c in order]]
    text = [data.schema.declaration(), ",".join(order)]
    text += [",".join("" if v != v else repr(v) for v in row) for row in values.tolist()]
    (tmp_path / "r.csv").write_text("\n".join(text) + "\n")
    assert_same(logs.read_all(tmp_path / "r.csv", paper), data)


def test_length_changes_for_estimation(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    cal = Calibration.from_model(paper, r0=100.0)
    dl = data.sensor_length_changes(cal)
    np.testing.assert_array_equal(dl, cal.apply(data.sensors))
    act = data.actuator_length_changes(paper)
    np.testing.assert_array_equal(act, data.actuators - paper.actuator_nominal_lengths)


# ------------------------------------------------------------------ ROS 2 ----


def _write_ros2(path: Path, rows: list[tuple[str, int, list[float]]], pad: int = 0) -> None:
    """A ROS 2 bag of Float64MultiArray messages; ``pad`` leading elements (data_offset)."""
    with open(path, "wb") as f:
        writer = Ros2Writer(f, compression=CompressionType.NONE)
        schema = writer.register_msgdef("std_msgs/msg/Float64MultiArray", FLOAT64_MULTIARRAY)
        for topic, ns, values in rows:
            msg = {
                "layout": {
                    "dim": [{"label": topic, "size": len(values), "stride": len(values)}],
                    "data_offset": pad,
                },
                "data": [-1.0] * pad + values,
            }
            writer.write_message(topic, schema, msg, log_time=ns)
        writer.finish()


def test_ros2_float64multiarray_log(tmp_path: Path, paper: rdsr.Model) -> None:
    rng = np.random.default_rng(5)
    n = 12
    ns = 1_700_000_000_000_000_000 + np.arange(n) * 20_000_000
    rods = paper.actuator_nominal_lengths + rng.normal(0, 1e-3, (n, 6))
    res = 100.0 + rng.normal(0, 1.0, (n, 18))
    tip = rng.normal(0, 1.0, (n, 3))
    rows = []
    for k in range(n):
        rows.append(("/rods", int(ns[k]), rods[k].tolist()))
        rows.append(("/stretch", int(ns[k]), res[k].tolist()))
        if k != 4:  # one force sample missing: NaN and a status flag, not a dropped row
            rows.append(("/tip_force", int(ns[k]), tip[k].tolist()))
    path = tmp_path / "ros2.mcap"
    _write_ros2(path, rows, pad=2)
    reader = logs.read_ros2_mcap(
        path,
        paper,
        actuator_topic="/rods",
        sensor_topic="/stretch",
        force_topics={"tip": "/tip_force"},
        chunk_rows=5,
    )
    chunks = list(reader)
    assert [len(c) for c in chunks] == [5, 5, 2]
    got = LogData.concatenate(chunks)
    np.testing.assert_array_equal(got.t, ns * 1e-9)
    assert _bits(got.actuators) == _bits(rods) and _bits(got.sensors) == _bits(res)
    np.testing.assert_array_equal(np.delete(got.forces[:, 0], 4, axis=0), np.delete(tip, 4, 0))
    assert np.isnan(got.forces[4]).all() and got.status[4] == RowStatus.FORCE_NAN


def test_ros2_hold_sync(tmp_path: Path, paper: rdsr.Model) -> None:
    """Rods at 10 Hz, sensors at 30 Hz: each sensor row holds the latest rod reading."""
    rows = []
    for k in range(9):
        ns = 1_000_000_000 + k * 33_000_000
        if k % 3 == 1:
            rows.append(("/rods", ns - 1000, [0.16 + k * 1e-3] * 6))
        rows.append(("/stretch", ns, [100.0 + k] * 18))
    path = tmp_path / "hold.mcap"
    _write_ros2(path, rows)
    got = logs.read_all(logs.read_ros2_mcap(path, paper, "/rods", "/stretch", sync="hold"))
    assert len(got) == 9
    assert np.isnan(got.actuators[0]).all() and got.status[0] == RowStatus.ACTUATOR_NAN
    np.testing.assert_array_equal(got.actuators[1:4, 0], 0.161)
    np.testing.assert_array_equal(got.actuators[4:7, 0], 0.164)
    np.testing.assert_array_equal(got.actuators[7:9, 0], 0.167)
    assert np.all(got.status[1:] == RowStatus.COMPLETE)
    np.testing.assert_array_equal(got.sensors[:, 0], 100.0 + np.arange(9))


def test_ros2_wrong_sizes_and_topics(tmp_path: Path, paper: rdsr.Model) -> None:
    path = tmp_path / "bad.mcap"
    _write_ros2(path, [("/rods", 10, [0.16] * 5), ("/stretch", 10, [100.0] * 18)])
    with pytest.raises(LogError, match=r"message 1 on /rods .*5 values, expected 6"):
        logs.read_all(logs.read_ros2_mcap(path, paper, "/rods", "/stretch"))
    with pytest.raises(LogError, match=r"topics \['/sensors'\] are not in the log"):
        logs.read_ros2_mcap(path, paper, "/rods", "/sensors")


# -------------------------------------------------------------- bad input ----


def _csv(tmp_path: Path, data: LogData, edit) -> Path:  # type: ignore[no-untyped-def]
    """A CSV log in the layout of earlier versions (a declaration and a units comment line
    before the header, no metadata file: the header is line 3), changed by ``edit``."""
    path = tmp_path / "log.csv"
    logs.write_csv(path, data)
    metadata_path(path).unlink()
    lines = [data.schema.declaration(), "# units: ...", *path.read_text().splitlines()]
    edit(lines)
    path.write_text("\n".join(lines) + "\n")
    return path


def test_missing_column(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    def drop_s5(lines: list[str]) -> None:
        for i in range(2, len(lines)):
            cells = lines[i].split(",")
            del cells[11]  # t, rod1..rod6, S1..S5: S5 is cell 11
            lines[i] = ",".join(cells)

    path = _csv(tmp_path, data, drop_s5)
    with pytest.raises(LogError, match=r"line 3: columns do not fit .*missing \['S5'\].*found"):
        logs.read_csv(path, paper)


def test_misspelt_column(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    path = _csv(tmp_path, data, lambda lines: lines.__setitem__(2, lines[2].replace("S5", "s5")))
    with pytest.raises(LogError, match=r"missing \['S5'\]; unexpected \['s5'\]"):
        logs.read_csv(path, paper)


def test_non_numeric_cell(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    def poison(lines: list[str]) -> None:
        cells = lines[10].split(",")
        cells[9] = "1.2.3"  # column S3 of data row 8 (file line 11)
        lines[10] = ",".join(cells)

    path = _csv(tmp_path, data, poison)
    with pytest.raises(LogError, match=r"line 11, column 'S3': '1\.2\.3' is not a number"):
        logs.read_all(path, paper)

    def no_time(lines: list[str]) -> None:
        lines[6] = "," + lines[6].split(",", 1)[1]  # data row 3 without its t

    with pytest.raises(LogError, match=r"line 7, column 't': time nan is not a finite number"):
        logs.read_all(_csv(tmp_path, data, no_time), paper)


def test_wrong_cell_count_and_inf(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    path = _csv(tmp_path, data, lambda lines: lines.__setitem__(7, lines[7] + ",1.0"))
    with pytest.raises(LogError, match="line 8: 32 cells, expected 31"):
        logs.read_all(path, paper)

    def inf(lines: list[str]) -> None:
        cells = lines[4].split(",")
        cells[1] = "inf"
        lines[4] = ",".join(cells)

    with pytest.raises(LogError, match="line 5, column 'rod1': inf is not finite"):
        logs.read_all(_csv(tmp_path, data, inf), paper)


def test_empty_and_nan_cells_are_kept(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    def blank(lines: list[str]) -> None:
        cells = lines[3].split(",")
        cells[19] = ""  # S13 of data row 0 (file line 4)
        cells[20] = "nan"  # S14
        lines[3] = ",".join(cells)

    back = logs.read_all(_csv(tmp_path, data, blank), paper)
    assert len(back) == len(data)
    assert back.missing_columns(0) == ["S13", "S14"] and back.status[0] == RowStatus.SENSOR_NAN


@pytest.mark.parametrize(
    ("row", "message"),
    [(20, "duplicate timestamp"), (21, "timestamps not sorted")],
)
def test_bad_timestamps(
    tmp_path: Path, paper: rdsr.Model, data: LogData, row: int, message: str
) -> None:
    t = data.t.copy()
    t[row] = t[19] if row == 20 else t[19] - 1e-3
    bad = LogData(data.schema, t, data.actuators, data.sensors, data.forces)
    with pytest.raises(LogError, match=message):  # the writers refuse it ...
        logs.write_csv(tmp_path / "x.csv", bad)
    # ... and so does the reader, for a file written by something else.
    path = _csv(tmp_path, data, lambda lines: None)
    lines = path.read_text().splitlines()
    cells = lines[3 + row].split(",")
    cells[0] = repr(float(t[row]))
    lines[3 + row] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    where = rf"line {4 + row}, column 't': {message}.*\(.*line {3 + row}\)"
    with pytest.raises(LogError, match=where):
        logs.read_all(path, paper, chunk_rows=20)  # the check spans chunk boundaries


def test_other_robot(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    path = _csv(tmp_path, data, lambda ls: ls.__setitem__(0, ls[0].replace("rdsr_2module", "x")))
    with pytest.raises(LogError, match=r"line 1: the log is for robot 'x', not 'rdsr_2module'"):
        logs.read_csv(path, paper)
    # A log of the paper robot read as the one-module robot (a robot file, no core needed).
    logs.write_csv(tmp_path / "p.csv", data)
    with pytest.raises(LogError, match="for robot 'rdsr_2module', not 'rdsr_1module'"):
        logs.read_csv(tmp_path / "p.csv", ROBOTS / "rdsr_1module.toml")
    logs.write_mcap(tmp_path / "p.mcap", data)
    with pytest.raises(LogError, match="for robot 'rdsr_2module', not 'rdsr_1module'"):
        logs.read_mcap(tmp_path / "p.mcap", ROBOTS / "rdsr_1module.toml")


def test_truncated_and_corrupt_mcap(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    path = tmp_path / "log.mcap"
    logs.write_mcap(path, data)
    raw = path.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(raw[: len(raw) * 3 // 5])
    with pytest.raises(LogError, match=r"cut\.mcap: truncated or corrupt MCAP file"):
        logs.read_all(tmp_path / "cut.mcap", paper)
    flipped = bytearray(raw)
    flipped[len(raw) * 2 // 5] ^= 0xFF  # inside the (single) chunk: its CRC catches it
    (tmp_path / "flip.mcap").write_bytes(bytes(flipped))
    with pytest.raises(LogError, match=r"flip\.mcap: truncated or corrupt MCAP file"):
        logs.read_all(tmp_path / "flip.mcap", paper)
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(LogError, match="truncated or corrupt"):
        logs.read_mcap(tmp_path / "junk.mcap", paper)


def _mcap_with_extra(tmp_path: Path, data: LogData, topic: str, ns: int, payload: dict) -> Path:
    """A log whose writer appends one hand-made message (as a foreign writer might)."""
    path = tmp_path / "extra.mcap"
    with logs.McapLogWriter(path, data.schema) as w:
        w.write(data)
        w._add(topic, ns, json.dumps(payload).encode())
    return path


def test_mcap_bad_messages(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    last_ns = round(data.t[-1] * 1e9)
    names = list(data.schema.sensor_names)
    row = {"t": float(data.t[-1]), **{n: 100.0 for n in names}}
    path = _mcap_with_extra(tmp_path, data, "/rdsr/sensors", last_ns, row)
    with pytest.raises(LogError, match="on /rdsr/sensors: duplicate timestamp"):
        logs.read_all(path, paper)
    path = _mcap_with_extra(tmp_path, data, "/rdsr/sensors", last_ns - 10**6, row)
    with pytest.raises(LogError, match="on /rdsr/sensors: timestamps not sorted"):
        logs.read_all(path, paper)
    bad = {**row, "S9": "high"}
    path = _mcap_with_extra(tmp_path, data, "/rdsr/sensors", last_ns + 10**6, bad)
    with pytest.raises(LogError, match=r"message \d+ on /rdsr/sensors.*column 'S9': 'high'"):
        logs.read_all(path, paper)
    typo = {k if k != "S9" else "s9": v for k, v in row.items()}
    path = _mcap_with_extra(tmp_path, data, "/rdsr/sensors", last_ns + 10**6, typo)
    with pytest.raises(LogError, match=r"missing \['S9'\], unexpected \['s9'\]"):
        logs.read_all(path, paper)


def test_not_an_rdsr_mcap(tmp_path: Path, paper: rdsr.Model) -> None:
    path = tmp_path / "ros.mcap"
    _write_ros2(path, [("/rods", 10, [0.16] * 6)])
    with pytest.raises(LogError, match=r"not an rdsr MCAP log: no /rdsr/actuators.*\['/rods'\]"):
        logs.read_mcap(path, paper)


def test_argument_errors(tmp_path: Path, paper: rdsr.Model, data: LogData) -> None:
    logs.write_csv(tmp_path / "a.csv", data)
    with pytest.raises(ValueError, match="chunk_rows: expected a positive integer"):
        logs.read_csv(tmp_path / "a.csv", paper, chunk_rows=0)
    with pytest.raises(ValueError, match="actuators: expected one of"):
        logs.read_csv(tmp_path / "a.csv", paper, actuators="meters")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"LogData.sensors: expected shape \(53, 18\)"):
        LogData(data.schema, data.t, data.actuators, data.sensors[:, :17], data.forces)
    with pytest.raises(ValueError, match="unknown log type"):
        logs.read_log(tmp_path / "a.txt", paper)
