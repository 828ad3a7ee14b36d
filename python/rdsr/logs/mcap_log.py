"""MCAP logs: JSON messages on the rdsr topics, and estimates written beside them."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import IO, Any, Literal

import numpy as np
from numpy.typing import NDArray

from rdsr._atomic import AtomicFile, AtomicWriter
from rdsr.logs.data import LogData, _write_all
from rdsr.logs.reader import LogReader, _Block, _check_for_writing, _chunk_rows, _Source
from rdsr.logs.schema import (
    _DATA_TOPICS,
    _UNITS,
    ACTUATOR_KINDS,
    FORMAT,
    SENSOR_KINDS,
    TOPIC_ACTUATORS,
    TOPIC_ESTIMATE,
    TOPIC_FORCE_TRUTH,
    TOPIC_SENSORS,
    ActuatorKind,
    LogError,
    LogSchema,
    PathLike,
    SensorKind,
    _kind,
    _robot_names,
)


def _mcap() -> Any:
    try:
        import mcap.writer
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError(
            "MCAP logs need the 'mcap' package (a dependency of rdsr): pip install 'mcap>=1.1'"
        ) from None
    return mcap


def _records(f: IO[bytes], path: str) -> Iterator[Any]:
    """The records of an MCAP stream in file order; bad bytes raise LogError."""
    _mcap()
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    it = iter(StreamReader(f, validate_crcs=True).records)
    n = 0
    while True:
        try:
            rec = next(it)
        except StopIteration:
            return
        except Exception as e:  # the mcap package raises many types on bad bytes
            raise LogError(
                f"{path}: truncated or corrupt MCAP file (after {n} messages, near byte "
                f"{_tell(f)}): {type(e).__name__}: {e}"
            ) from e
        if isinstance(rec, Message):
            n += 1
        yield rec


def _tell(f: IO[bytes]) -> str:
    try:
        return str(f.tell())
    except (OSError, ValueError):
        return "?"


@dataclass
class _Msg:
    index: int  # 1-based message number in the file
    topic: str
    log_time: int  # ns
    channel: Any
    schema: Any
    data: bytes
    file: str = ""  # the MCAP file (a bag folder may hold several)


class _McapMessages:
    """Messages of chosen topics in file order, with the channels seen before the first."""

    def __init__(self, path: PathLike, topics: Sequence[str]) -> None:
        self.path = os.fspath(path)
        self._topics = set(topics)
        self._f: IO[bytes] = open(self.path, "rb")  # noqa: SIM115 (kept open)
        self._schemas: dict[int, Any] = {}
        self.channels: dict[int, Any] = {}
        self._it = self._iter()
        self.first: _Msg | None = None
        try:
            self.first = next(self._it, None)
        except BaseException:
            self._f.close()
            raise
        self.channels_at_first = dict(self.channels)

    def _iter(self) -> Iterator[_Msg]:
        from mcap.records import Channel, Message, Schema

        n = 0
        for rec in _records(self._f, self.path):
            if isinstance(rec, Schema):
                self._schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                self.channels[rec.id] = rec
            elif isinstance(rec, Message):
                n += 1
                ch = self.channels.get(rec.channel_id)
                if ch is None:
                    raise LogError(
                        f"{self.path}: message {n} refers to channel {rec.channel_id}, which "
                        "has no Channel record before it (corrupt MCAP)"
                    )
                if ch.topic in self._topics:
                    yield _Msg(
                        n, ch.topic, rec.log_time, ch, self._schemas.get(ch.schema_id), rec.data
                    )

    def __iter__(self) -> Iterator[_Msg]:
        if self.first is not None:
            first, self.first = self.first, None
            yield first
        yield from self._it

    def topics_seen(self) -> list[str]:
        return sorted({c.topic for c in self.channels.values()})

    def close(self) -> None:
        self._f.close()


class _RowGrouper:
    """Groups messages with the same log_time into rows; checks their order."""

    def __init__(self, path: str, slots: Mapping[str, slice], n_values: int) -> None:
        self.path = path
        self.slots = slots
        self.n_values = n_values
        self.time: int | None = None
        self.t: float | None = None
        self.filled: set[str] = set()
        self.values = np.full(n_values, np.nan)
        self.where = ""

    def add(self, msg: _Msg, values: NDArray[np.float64], t: float | None) -> tuple | None:
        """Adds a message; returns the finished previous row (t, values, where) if any."""
        done = None
        if self.time is not None and msg.log_time < self.time:
            raise LogError(
                f"{self.path}: message {msg.index} on {msg.topic}: timestamps not sorted: "
                f"log_time {msg.log_time} ns comes after {self.time} ns"
            )
        if self.time is None or msg.log_time > self.time:
            done = self.finish()
            self.time = msg.log_time
            self.where = f"{self.path}: row at log_time {msg.log_time} ns (message {msg.index})"
        elif msg.topic in self.filled:
            raise LogError(
                f"{self.path}: message {msg.index} on {msg.topic}: duplicate timestamp: a "
                f"second message at log_time {msg.log_time} ns"
            )
        if t is not None:
            if self.t is not None and t != self.t:
                raise LogError(
                    f"{self.path}: message {msg.index} on {msg.topic}: its t = {t!r} s differs "
                    f"from t = {self.t!r} s of the other messages at log_time {msg.log_time} ns"
                )
            self.t = t
        self.values[self.slots[msg.topic]] = values
        self.filled.add(msg.topic)
        return done

    def finish(self) -> tuple | None:
        if self.time is None:
            return None
        t = self.t if self.t is not None else self.time * 1e-9
        out = (t, self.values, self.where)
        self.time, self.t, self.filled = None, None, set()
        self.values = np.full(self.n_values, np.nan)
        return out


def _rows_to_blocks(rows: Iterator[tuple], size: int = 4096) -> Iterator[_Block]:
    buf: list[tuple] = []
    for row in rows:
        buf.append(row)
        if len(buf) == size:
            yield _rows_block(buf)
            buf = []
    if buf:
        yield _rows_block(buf)


def _rows_block(buf: list[tuple]) -> _Block:
    wheres = [r[2] for r in buf]
    return _Block(
        np.array([r[0] for r in buf], dtype=np.float64),
        np.array([r[1] for r in buf], dtype=np.float64),
        lambda i: wheres[i],
    )


def _slots(
    schema: LogSchema, actuator_topic: str, sensor_topic: str, force_topics: Mapping[str, str]
) -> dict[str, slice]:
    """Slice of the data columns each topic fills; ``force_topics`` maps point -> topic."""
    na, ns = len(schema.actuator_names), len(schema.sensor_names)
    out = {actuator_topic: slice(0, na), sensor_topic: slice(na, na + ns)}
    for k, p in enumerate(schema.force_points):
        out[force_topics[p]] = slice(na + ns + 3 * k, na + ns + 3 * k + 3)
    return out


class _McapSource(_Source):
    def __init__(
        self, path: PathLike, robot: Any, actuators: str | None, sensors: str | None
    ) -> None:
        self.path = os.fspath(path)
        self._msgs = _McapMessages(path, _DATA_TOPICS)
        try:
            self._open(robot, actuators, sensors)
        except BaseException:
            self._msgs.close()
            raise

    def _open(self, robot: Any, actuators: str | None, sensors: str | None) -> None:
        name, act_names, sen_names = _robot_names(robot)
        by_topic: dict[str, Any] = {}
        for ch in self._msgs.channels_at_first.values():
            if ch.topic in _DATA_TOPICS:
                if ch.topic in by_topic:
                    raise LogError(f"{self.path}: two channels for topic {ch.topic}")
                by_topic[ch.topic] = ch
        for topic in (TOPIC_ACTUATORS, TOPIC_SENSORS):
            if topic not in by_topic:
                raise LogError(
                    f"{self.path}: not an rdsr MCAP log: no {topic} channel before the first "
                    f"message; channels found: {self._msgs.topics_seen()}"
                )
        for topic, ch in by_topic.items():
            md = dict(ch.metadata)
            where = f"{self.path}: channel {topic}"
            if md.get("format") != FORMAT:
                raise LogError(f"{where}: metadata format = {md.get('format')!r}, not {FORMAT!r}")
            if ch.message_encoding != "json":
                raise LogError(f"{where}: message encoding {ch.message_encoding!r}, not 'json'")
            if md.get("robot") != name:
                raise LogError(f"{where}: the log is for robot {md.get('robot')!r}, not {name!r}")
        act_ch, sen_ch = by_topic[TOPIC_ACTUATORS], by_topic[TOPIC_SENSORS]
        _check_names(self.path, TOPIC_ACTUATORS, act_ch.metadata, act_names, name)
        _check_names(self.path, TOPIC_SENSORS, sen_ch.metadata, sen_names, name)
        act_kind = _kind(
            "actuators",
            actuators,
            act_ch.metadata.get("kind"),
            ACTUATOR_KINDS,
            f"{self.path}: channel {TOPIC_ACTUATORS} metadata 'kind'",
        )
        sen_kind = _kind(
            "sensors",
            sensors,
            sen_ch.metadata.get("kind"),
            SENSOR_KINDS,
            f"{self.path}: channel {TOPIC_SENSORS} metadata 'kind'",
        )
        points: tuple[str, ...] = ()
        if TOPIC_FORCE_TRUTH in by_topic:
            try:
                points = tuple(json.loads(by_topic[TOPIC_FORCE_TRUTH].metadata.get("points", "")))
            except (TypeError, ValueError):
                raise LogError(
                    f"{self.path}: channel {TOPIC_FORCE_TRUTH}: metadata 'points' is not a "
                    "JSON list of point labels"
                ) from None
        try:
            self.schema = LogSchema(
                name, tuple(act_names), tuple(sen_names), act_kind, sen_kind, points
            )
        except ValueError as e:
            raise LogError(f"{self.path}: {e}") from None
        self._fields = {
            TOPIC_ACTUATORS: list(self.schema.actuator_names),
            TOPIC_SENSORS: list(self.schema.sensor_names),
            TOPIC_FORCE_TRUTH: list(self.schema.force_columns),
        }
        self._known_ids = {ch.id for ch in by_topic.values()}

    def close(self) -> None:
        self._msgs.close()

    def blocks(self) -> Iterator[_Block]:
        na, ns = len(self.schema.actuator_names), len(self.schema.sensor_names)
        slots = {
            TOPIC_ACTUATORS: slice(0, na),
            TOPIC_SENSORS: slice(na, na + ns),
            TOPIC_FORCE_TRUTH: slice(na + ns, len(self.schema.data_columns)),
        }
        grouper = _RowGrouper(self.path, slots, len(self.schema.data_columns))

        def rows() -> Iterator[tuple]:
            for msg in self._msgs:
                if msg.channel.id not in self._known_ids:
                    raise LogError(
                        f"{self.path}: message {msg.index}: channel for {msg.topic} registered "
                        "after the first message (rdsr-log v1 registers every channel first)"
                    )
                t, values = _decode_json_row(self.path, msg, self._fields[msg.topic])
                done = grouper.add(msg, values, t)
                if done is not None:
                    yield done
            done = grouper.finish()
            if done is not None:
                yield done

        yield from _rows_to_blocks(rows())


def _check_names(
    path: str, topic: str, metadata: Mapping[str, str], expected: Sequence[str], robot: str
) -> None:
    try:
        found = json.loads(metadata.get("names", ""))
    except (TypeError, ValueError):
        raise LogError(f"{path}: channel {topic}: metadata 'names' is not a JSON list") from None
    if list(found) != list(expected):
        raise LogError(
            f"{path}: channel {topic}: names do not fit robot {robot!r}: expected "
            f"{list(expected)}, found {found}"
        )


_NUMBER_TYPES = frozenset({float, int, type(None)})


def _decode_json_row(
    path: str, msg: _Msg, fields: Sequence[str]
) -> tuple[float | None, NDArray[np.float64]]:
    """(t or None, values in ``fields`` order; null -> NaN) of one JSON message."""
    try:
        obj = json.loads(msg.data, parse_int=float, parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as e:
        raise LogError(f"{_msg_where(path, msg)}: not JSON: {e}") from None
    if not isinstance(obj, dict):
        raise LogError(f"{_msg_where(path, msg)}: expected a JSON object, got {type(obj).__name__}")
    t = obj.pop("t", None)
    if obj.keys() != set(fields):
        missing = [f for f in fields if f not in obj]
        unexpected = sorted(set(obj) - set(fields))
        raise LogError(
            f"{_msg_where(path, msg)}: fields do not fit: missing {missing}, unexpected "
            f"{unexpected}; expected t and {list(fields)}"
        )
    raw = [obj[f] for f in fields]
    if not set(map(type, raw)) <= _NUMBER_TYPES:  # bool, str, list, dict: name the first
        for f, v in zip(fields, raw):
            if type(v) not in _NUMBER_TYPES:
                raise LogError(f"{_msg_where(path, msg)}, column {f!r}: {v!r} is not a number")
    if type(t) not in _NUMBER_TYPES:
        raise LogError(f"{_msg_where(path, msg)}, column 't': {t!r} is not a number")
    values = np.array(raw, dtype=np.float64)  # None -> NaN
    if np.isinf(values).any():  # 1e999 or a 400-digit integer parse as infinity
        f = fields[int(np.flatnonzero(np.isinf(values))[0])]
        raise LogError(f"{_msg_where(path, msg)}, column {f!r}: the number is out of range")
    if t is not None and not math.isfinite(t):
        raise LogError(f"{_msg_where(path, msg)}, column 't': the number is out of range")
    return (None if t is None else float(t)), values


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number")


def _msg_where(path: str, msg: _Msg) -> str:
    return f"{path}: message {msg.index} on {msg.topic} (log_time {msg.log_time} ns)"


def _json_schema(title: str, fields: Sequence[str], unit: str) -> bytes:
    props: dict[str, Any] = {"t": {"type": "number", "description": "time, s"}}
    for f in fields:
        props[f] = {"type": ["number", "null"], "description": f"{unit}; null = missing"}
    doc = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": props,
        "required": ["t", *fields],
        "additionalProperties": False,
    }
    return json.dumps(doc).encode()


def _json_row(t: float, fields: Sequence[str], values: Sequence[float]) -> bytes:
    obj: dict[str, float | None] = {"t": t}
    for f, v in zip(fields, values):
        obj[f] = None if v != v else v
    return json.dumps(obj, allow_nan=False).encode()


def _ns(t: float, where: str, offset_ns: int = 0) -> int:
    ns = offset_ns + round(t * 1e9)
    if ns < 0:
        raise LogError(
            f"{where}: t = {t!r} s is before the log's start (time offset {offset_ns} ns); "
            "MCAP log times are unsigned ns"
        )
    return ns


class McapLogWriter(AtomicWriter):
    """Writes an MCAP log chunk by chunk (see the module doc for the layout).

    The file is written to a temporary file beside ``path`` and renamed onto ``path``
    (replacing a file there) by :meth:`close`; an exception inside a ``with`` block
    (or :meth:`abort`) leaves ``path`` as it was.

    Args:
        path: the file.
        schema: the log's columns and kinds.
        estimate_fields: names of the numeric fields of ``/rdsr/estimate`` messages (e.g.
            ``("fx_tip", "fy_tip", "fz_tip")``, N, global); empty = no estimate channel.
        compression: ``"lz4"`` or ``"none"``.
        time_offset_ns: added to ``round(t * 1e9)`` for every message's log time, ns:
            the wall-clock time of ``t = 0`` for logs with relative times (the messages'
            ``t`` stays the log's own).
        scene: a :class:`rdsr.logs.foxglove.FoxgloveScene`: estimates given to
            :meth:`write_estimate` also become ``foxglove.SceneUpdate`` and
            ``foxglove.FrameTransforms`` messages.
    """

    def __init__(
        self,
        path: PathLike,
        schema: LogSchema,
        estimate_fields: Sequence[str] = (),
        compression: Literal["lz4", "none"] = "lz4",
        time_offset_ns: int = 0,
        scene: Any = None,
    ) -> None:
        mc = _mcap()
        if isinstance(time_offset_ns, bool) or not isinstance(time_offset_ns, int):
            raise TypeError(f"time_offset_ns: expected an int (ns), got {time_offset_ns!r}")
        self.time_offset_ns = time_offset_ns
        self.scene = scene
        self.path = os.fspath(path)
        self.schema = schema
        self.estimate_fields = tuple(estimate_fields)
        if "t" in self.estimate_fields or len(set(self.estimate_fields)) != len(
            self.estimate_fields
        ):
            raise ValueError(f"estimate_fields: must be unique and not 't': {estimate_fields}")
        types = {"lz4": mc.writer.CompressionType.LZ4, "none": mc.writer.CompressionType.NONE}
        if compression not in types:
            raise ValueError(f"compression: expected 'lz4' or 'none', got {compression!r}")
        self._prev: tuple[float, str] | None = None
        self._prev_ns = -1
        self._rows = 0
        self._est_prev: float | None = None
        self._out = AtomicFile(self.path, "wb")
        self._f: IO[bytes] = self._out.file
        self._w = mc.writer.Writer(self._f, compression=types[compression])
        self._w.start(profile="", library="rdsr.logs")
        base = {"format": FORMAT, "robot": schema.robot}
        self._ch: dict[str, int] = {}

        def channel(
            topic: str, title: str, fields: Sequence[str], unit: str, meta: dict[str, str]
        ) -> None:
            sid = self._w.register_schema(title, "jsonschema", _json_schema(title, fields, unit))
            self._ch[topic] = self._w.register_channel(
                topic, "json", sid, metadata={**base, "unit": unit, **meta}
            )

        channel(
            TOPIC_ACTUATORS,
            "rdsr.Actuators",
            schema.actuator_names,
            _UNITS[schema.actuators],
            {"kind": schema.actuators, "names": json.dumps(list(schema.actuator_names))},
        )
        channel(
            TOPIC_SENSORS,
            "rdsr.Sensors",
            schema.sensor_names,
            _UNITS[schema.sensors],
            {"kind": schema.sensors, "names": json.dumps(list(schema.sensor_names))},
        )
        if schema.force_points:
            channel(
                TOPIC_FORCE_TRUTH,
                "rdsr.ForceTruth",
                schema.force_columns,
                "N",
                {
                    "kind": "force",
                    "frame": "global",
                    "points": json.dumps(list(schema.force_points)),
                    "names": json.dumps(list(schema.force_columns)),
                },
            )
        if self.estimate_fields:
            channel(
                TOPIC_ESTIMATE,
                "rdsr.Estimate",
                self.estimate_fields,
                "see names",
                {"kind": "estimate", "names": json.dumps(list(self.estimate_fields))},
            )
        if scene is not None:
            from rdsr.logs.foxglove import schema_bytes

            for topic, name, file in scene.channels:
                sid = self._w.register_schema(name, "jsonschema", schema_bytes(file))
                self._ch[topic] = self._w.register_channel(topic, "json", sid, metadata=base)

    def write(self, data: LogData) -> None:
        """Appends the rows of ``data`` (same schema; times after the rows written so far)."""
        _check_for_writing(self, data)
        s = self.schema
        act, sen = data.actuators.tolist(), data.sensors.tolist()
        forces = data.forces_flat.tolist()
        for i, t in enumerate(data.t.tolist()):
            where = f"row {self._rows + i}"
            ns = _ns(t, where, self.time_offset_ns)
            if ns <= self._prev_ns:
                raise LogError(
                    f"{where}: t = {t!r} s rounds to {ns} ns, not after the previous row's "
                    f"{self._prev_ns} ns (MCAP times are whole ns)"
                )
            self._prev_ns = ns
            self._add(TOPIC_ACTUATORS, ns, _json_row(t, s.actuator_names, act[i]))
            self._add(TOPIC_SENSORS, ns, _json_row(t, s.sensor_names, sen[i]))
            if s.force_points:
                self._add(TOPIC_FORCE_TRUTH, ns, _json_row(t, s.force_columns, forces[i]))
        self._rows += len(data)

    def write_estimate(
        self, t: float, values: Mapping[str, float], estimate: Any = None, status: str = ""
    ) -> None:
        """Appends one ``/rdsr/estimate`` message at time ``t`` (s).

        Args:
            t: time, s (strictly increasing over estimate messages).
            values: one number per ``estimate_fields`` name (NaN/None = missing).
            estimate: the row's :class:`rdsr.Estimate` (or None): with a ``scene``, its
                shape and forces as Foxglove messages at the same log time.
            status: the row's status (in the scene entity's metadata).
        """
        if not self.estimate_fields:
            raise ValueError("write_estimate: the writer was made without estimate_fields")
        if set(values) != set(self.estimate_fields):
            raise ValueError(
                f"write_estimate: expected fields {list(self.estimate_fields)}, got {list(values)}"
            )
        t = float(t)
        if not math.isfinite(t) or (self._est_prev is not None and t <= self._est_prev):
            raise LogError(
                f"write_estimate: t = {t!r} s must be finite and after {self._est_prev!r} s"
            )
        self._est_prev = t
        row = [
            float("nan") if values[f] is None else float(values[f]) for f in self.estimate_fields
        ]
        ns = _ns(t, "estimate", self.time_offset_ns)
        self._add(TOPIC_ESTIMATE, ns, _json_row(t, self.estimate_fields, row))
        if self.scene is not None:
            for topic, payload in self.scene.messages(ns, estimate, status):
                self._add(topic, ns, payload)

    def _add(self, topic: str, ns: int, payload: bytes) -> None:
        self._w.add_message(self._ch[topic], log_time=ns, data=payload, publish_time=ns)

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        """Adds an MCAP metadata record (``name``, string keys and values)."""
        self._w.add_metadata(name, {str(k): str(v) for k, v in values.items()})

    def close(self) -> None:
        """Writes the summary and puts the file in place. Idempotent."""
        if not self._out.done:
            try:
                self._w.finish()
            except BaseException:
                self._out.discard()
                raise
            self._out.commit()


@dataclass(frozen=True, eq=False)
class EstimateLog:
    """Estimate rows: ``t`` (s, shape (n,)) and ``values`` (shape (n, len(fields)))."""

    fields: tuple[str, ...]
    t: NDArray[np.float64]
    values: NDArray[np.float64]

    def __getitem__(self, field: str) -> NDArray[np.float64]:
        return self.values[:, self.fields.index(field)]


def write_mcap(
    path: PathLike,
    data: LogData | Iterable[LogData],
    schema: LogSchema | None = None,
    estimates: EstimateLog | None = None,
    compression: Literal["lz4", "none"] = "lz4",
) -> None:
    """Writes a log (one :class:`LogData` or an iterable of chunks) as MCAP, and estimates."""
    fields = () if estimates is None else estimates.fields

    def make(p: PathLike, s: LogSchema) -> McapLogWriter:
        return McapLogWriter(p, s, estimate_fields=fields, compression=compression)

    def after(w: McapLogWriter) -> None:
        if estimates is not None:
            for t, row in zip(estimates.t.tolist(), estimates.values.tolist()):
                w.write_estimate(t, dict(zip(estimates.fields, row)))

    _write_all(make, path, data, schema, after)


def read_mcap(
    path: PathLike,
    robot: Any,
    chunk_rows: int = 10_000,
    actuators: ActuatorKind | None = None,
    sensors: SensorKind | None = None,
) -> LogReader:
    """Reads an rdsr MCAP log (written by :func:`write_mcap`) in chunks of ``chunk_rows``.

    Arguments as :func:`read_csv`. Messages on other topics (e.g. ``/rdsr/estimate``) are
    not rows; read estimates with :func:`read_mcap_estimates`.

    Raises:
        LogError: not an rdsr log, another robot, wrong names, bad JSON, unsorted or
            duplicate timestamps, a truncated or corrupt file (naming the message).
    """
    chunk_rows = _chunk_rows(chunk_rows)
    return LogReader(_McapSource(path, robot, actuators, sensors), chunk_rows)


def read_mcap_estimates(path: PathLike) -> EstimateLog:
    """The ``/rdsr/estimate`` messages of an MCAP log (all in memory)."""
    msgs = _McapMessages(path, (TOPIC_ESTIMATE,))
    try:
        fields: list[str] | None = None
        ts: list[float] = []
        rows: list[NDArray[np.float64]] = []
        for msg in msgs:
            if fields is None:
                fields = json.loads(msg.channel.metadata.get("names", "[]"))
            t, values = _decode_json_row(msgs.path, msg, fields)
            t = msg.log_time * 1e-9 if t is None else t
            if ts and t <= ts[-1]:
                raise LogError(
                    f"{msgs.path}: message {msg.index} on {TOPIC_ESTIMATE}: t = {t!r} s is not "
                    f"after {ts[-1]!r} s"
                )
            ts.append(t)
            rows.append(values)
        if fields is None:
            for ch in msgs.channels.values():
                if ch.topic == TOPIC_ESTIMATE:
                    fields = json.loads(ch.metadata.get("names", "[]"))
        fields = fields or []
        values_arr = np.array(rows) if rows else np.zeros((0, len(fields)))
        return EstimateLog(tuple(fields), np.array(ts, dtype=np.float64), values_arr)
    finally:
        msgs.close()
