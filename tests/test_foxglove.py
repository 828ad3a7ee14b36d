"""MCAP estimates as Foxglove scenes (rdsr.logs.foxglove): every SceneUpdate and
FrameTransforms message is valid against the JSON schemas the file carries and parses
into Foxglove's official protobuf classes; the geometry is the estimate's; log times
are the log's own (a CSV's recorded start, or --start-time)."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

import rdsr
from rdsr.batch import estimate_log
from rdsr.logs import read_all, read_mcap, read_mcap_estimates, write_csv
from rdsr.logs.foxglove import TOPIC_SCENE, TOPIC_TRANSFORMS, schema_bytes
from synthetic_logs import synthetic_log

jsonschema = pytest.importorskip("jsonschema")
pytest.importorskip("foxglove_schemas_protobuf")
from google.protobuf import json_format  # noqa: E402
from google.protobuf.descriptor import FieldDescriptor  # noqa: E402
from google.protobuf.duration_pb2 import Duration  # noqa: E402
from google.protobuf.timestamp_pb2 import Timestamp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
START = "2026-12-15T06:00:00.25Z"
START_NS = 1_797_314_400_250_000_000


def _generator():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("fg", ROOT / "scripts" / "foxglove_jsonschema.py")
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def test_shipped_schemas_are_the_official_definitions_regenerated() -> None:
    for name, text in _generator().schemas().items():
        assert schema_bytes(name) == text, (
            f"{name}.json is stale: run scripts/foxglove_jsonschema.py"
        )


def _messages(path: Path) -> list[tuple[str, int, dict, bytes]]:
    from mcap.reader import make_reader

    out = []
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.topic in (TOPIC_SCENE, TOPIC_TRANSFORMS):
                assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
                out.append((channel.topic, message.log_time, json.loads(message.data), schema.data))
    return out


def _to_proto_json(obj: dict, descriptor) -> dict:  # type: ignore[no-untyped-def]
    """Foxglove JSON (time as {sec, nsec}) to protobuf's JSON mapping (RFC 3339 strings)."""
    out = {}
    for key, value in obj.items():
        field = descriptor.fields_by_name[key]  # KeyError: a field the official type lacks
        if field.type == FieldDescriptor.TYPE_MESSAGE:
            name = field.message_type.full_name

            def conv(v, name=name, field=field):  # type: ignore[no-untyped-def]
                if name == "google.protobuf.Timestamp":
                    return Timestamp(seconds=v["sec"], nanos=v["nsec"]).ToJsonString()
                if name == "google.protobuf.Duration":
                    return Duration(seconds=v["sec"], nanos=v["nsec"]).ToJsonString()
                return _to_proto_json(v, field.message_type)

            value = [conv(v) for v in value] if isinstance(value, list) else conv(value)
        out[key] = value
    return out


@pytest.fixture(scope="module")
def estimated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, rdsr.Model, object]:
    model = rdsr.Model.paper()
    data, cal = synthetic_log(model, 6)
    folder = tmp_path_factory.mktemp("fox")
    log = folder / "log.csv"
    write_csv(log, data)
    lines = log.read_text().splitlines(keepends=True)
    # Row 3 loses its rod1 reading: not estimated, its scene entity is deleted.
    header = next(i for i, ln in enumerate(lines) if ln.startswith("t,"))
    cells = lines[header + 4].split(",")
    cells[1] = ""
    lines[header + 4] = ",".join(cells)
    lines.insert(0, f"# start: {START}\n")  # a comment before the header
    log.write_text("".join(lines))
    out = folder / "est.mcap"
    summary = estimate_log(model, log, out, calibration=cal, force_points=("tip", 0.16))
    assert summary.rows == 6 and summary.status_counts["not_estimated"] == 1
    return out, model, data


def test_every_message_is_valid_against_the_schemas(estimated) -> None:  # type: ignore[no-untyped-def]
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    out, _, _ = estimated
    msgs = _messages(out)
    assert [m[0] for m in msgs].count(TOPIC_SCENE) == 6  # one per row, estimated or not
    assert [m[0] for m in msgs].count(TOPIC_TRANSFORMS) == 5
    proto = {TOPIC_SCENE: SceneUpdate, TOPIC_TRANSFORMS: FrameTransforms}
    for topic, _, obj, schema_data in msgs:
        schema = json.loads(schema_data)
        assert schema_data == schema_bytes(schema["title"].split(".")[1])
        jsonschema.Draft202012Validator(schema).validate(obj)
        json_format.ParseDict(_to_proto_json(obj, proto[topic].DESCRIPTOR), proto[topic]())
    # The validator is not vacuous: a message without a required field, or with a
    # string where a number belongs, is refused.
    scene = next(m for m in msgs if m[0] == TOPIC_SCENE and m[2]["entities"])
    validator = jsonschema.Draft202012Validator(json.loads(scene[3]))
    bad = json.loads(json.dumps(scene[2]))
    del bad["entities"][0]["lines"][0]["thickness"]
    assert not validator.is_valid(bad)
    bad = json.loads(json.dumps(scene[2]))
    bad["entities"][0]["arrows"][0]["shaft_length"] = "1"
    assert not validator.is_valid(bad)


def test_scene_geometry_is_the_estimate_and_times_are_the_logs(estimated) -> None:  # type: ignore[no-untyped-def]
    out, model, data = estimated
    est = read_mcap_estimates(out)  # the estimate channel keeps working
    assert est.values.shape[0] == 6
    np.testing.assert_array_equal(est.t, data.t)  # message t: the log's own (relative) t
    rows = read_all(read_mcap(out, model))
    np.testing.assert_array_equal(rows.t, data.t)
    msgs = _messages(out)
    scenes = [m for m in msgs if m[0] == TOPIC_SCENE]
    tfs = [m for m in msgs if m[0] == TOPIC_TRANSFORMS]
    expected_ns = [START_NS + round(t * 1e9) for t in data.t]
    assert [m[1] for m in scenes] == expected_ns  # log times from the recorded start
    assert scenes[3][2]["entities"] == [] and scenes[3][2]["deletions"][0]["id"] == "rdsr/robot"
    k = 0
    for i, (_, ns, obj, _) in enumerate(scenes):
        if i == 3:
            continue
        ent = obj["entities"][0]
        assert ent["timestamp"] == {"sec": ns // 10**9, "nsec": ns % 10**9}
        tip = np.array([est["tip_x"][i], est["tip_y"][i], est["tip_z"][i]])
        last = ent["lines"][0]["points"][-1]
        # Points are rounded to 1e-7 m in the messages: equal to within half of that.
        assert np.allclose([last["x"], last["y"], last["z"]], tip, rtol=0, atol=5.1e-8)
        assert len(ent["lines"]) == 1 + len(model.sensor_names)
        assert len(ent["arrows"]) == 2
        arrow = ent["arrows"][0]  # the tip force: from the tip along the force, 0.02 m/N
        f = np.array([est[f"f{c}_tip"][i] for c in "xyz"])
        p = arrow["pose"]["position"]
        assert np.allclose([p["x"], p["y"], p["z"]], tip, rtol=0, atol=5.1e-8)
        q = arrow["pose"]["orientation"]
        x, y, z, w = q["x"], q["y"], q["z"], q["w"]
        e_x = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])
        assert np.allclose(e_x, f / np.linalg.norm(f), rtol=0, atol=1e-12)
        total = arrow["shaft_length"] + arrow["head_length"]
        assert math.isclose(total, 0.02 * np.linalg.norm(f), rel_tol=1e-12)
        tf = tfs[k][2]["transforms"]
        k += 1
        assert [t["child_frame_id"] for t in tf] == ["rdsr_base", "rdsr_tip", "rdsr_0.16"]
        tr = tf[1]["translation"]
        assert np.allclose([tr["x"], tr["y"], tr["z"]], tip, rtol=0, atol=5.1e-8)


def test_start_time_option_and_epoch_times(tmp_path: Path) -> None:
    from rdsr.logs import LogError
    from rdsr.logs.formats import parse_start_time

    assert parse_start_time(START) == 1_797_314_400.25
    assert parse_start_time("1765778400.25") == 1765778400.25
    with pytest.raises(LogError, match="has no time zone"):
        parse_start_time("2026-12-15T06:00:00")
    with pytest.raises(LogError, match=r"'yesterday' is neither ISO 8601"):
        parse_start_time("yesterday")
    model = rdsr.Model.paper()
    data, cal = synthetic_log(model, 2)
    write_csv(tmp_path / "log.csv", data)
    estimate_log(model, tmp_path / "log.csv", tmp_path / "e.mcap", calibration=cal, start_time=5.0)
    assert [m[1] for m in _messages(tmp_path / "e.mcap")][::2] == [5_000_000_000, 5_010_000_000]


def test_cli_start_time_and_no_foxglove(tmp_path: Path) -> None:
    from rdsr import cli

    model = rdsr.Model.paper()
    data, _ = synthetic_log(model, 2)
    write_csv(tmp_path / "log.csv", data)
    base = ["estimate", "--log", str(tmp_path / "log.csv"), "--r0", "100", "--quiet"]
    out = tmp_path / "a.mcap"
    assert cli.main([*base, "--out", str(out), "--start-time", START]) == 0
    assert [m[1] for m in _messages(out)][::2] == [START_NS, START_NS + 10_000_000]
    out = tmp_path / "b.mcap"
    assert cli.main([*base, "--out", str(out), "--no-foxglove"]) == 0
    assert _messages(out) == [] and read_mcap_estimates(out).values.shape[0] == 2
    assert cli.main([*base, "--out", str(tmp_path / "c.mcap"), "--start-time", "noon"]) == 2
    assert cli.main([*base, "--out", str(tmp_path / "d.mcap"), "--arrow-scale", "0"]) == 2
