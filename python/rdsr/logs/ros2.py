"""ROS 2 logs in MCAP: ``std_msgs/msg/Float64MultiArray`` messages on named topics."""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from rdsr.logs.mcap_log import _McapMessages, _Msg, _RowGrouper, _rows_to_blocks, _slots
from rdsr.logs.reader import LogReader, _Block, _chunk_rows, _Source
from rdsr.logs.schema import (
    _FLOAT64_MULTIARRAY,
    ActuatorKind,
    LogError,
    LogSchema,
    PathLike,
    SensorKind,
    _robot_names,
)


class _Ros2Source(_Source):
    def __init__(
        self,
        path: PathLike,
        robot: Any,
        actuator_topic: str,
        sensor_topic: str,
        force_topics: Mapping[str, str],
        actuators: str,
        sensors: str,
        sync: str,
    ) -> None:
        try:
            from mcap_ros2.decoder import DecoderFactory
        except ImportError:  # pragma: no cover - depends on the environment
            raise ImportError(
                "ROS 2 logs need 'mcap-ros2-support': pip install 'rdsr[mcap]'"
            ) from None
        if sync not in ("exact", "hold"):
            raise ValueError(f"sync: expected 'exact' or 'hold', got {sync!r}")
        self.path = os.fspath(path)
        name, act_names, sen_names = _robot_names(robot)
        self.schema = LogSchema(
            name,
            tuple(act_names),
            tuple(sen_names),
            actuators,  # type: ignore[arg-type]
            sensors,
            tuple(force_topics),  # type: ignore[arg-type]
        )
        self._slots = _slots(self.schema, actuator_topic, sensor_topic, force_topics)
        self._sensor_topic = sensor_topic
        topic_list = [actuator_topic, sensor_topic, *force_topics.values()]
        if len(set(topic_list)) != len(topic_list):
            raise ValueError(f"topics must differ: {topic_list}")
        self._topic_list = topic_list
        self._sizes = {actuator_topic: len(act_names), sensor_topic: len(sen_names)}
        self._sizes.update({tp: 3 for tp in force_topics.values()})
        self._sync = sync
        self._factory = DecoderFactory()
        self._decoders: dict[int, Any] = {}
        self._msgs = _McapMessages(path, topic_list)
        self._check_topics_in_summary()

    def _check_topics_in_summary(self) -> None:
        from mcap.reader import make_reader

        try:
            with open(self.path, "rb") as f:
                summary = make_reader(f).get_summary()
        except Exception:  # no usable summary (e.g. truncated): checked while reading
            return
        if summary is None:
            return
        found = sorted({c.topic for c in summary.channels.values()})
        missing = [tp for tp in self._topic_list if tp not in found]
        if missing:
            self._msgs.close()
            raise LogError(f"{self.path}: topics {missing} are not in the log; topics: {found}")

    def close(self) -> None:
        self._msgs.close()

    def _decode(self, msg: _Msg) -> NDArray[np.float64]:
        where = f"{self.path}: message {msg.index} on {msg.topic} (log_time {msg.log_time} ns)"
        dec = self._decoders.get(msg.channel.id)
        if dec is None:
            if msg.schema is None or msg.schema.name != _FLOAT64_MULTIARRAY:
                got = None if msg.schema is None else msg.schema.name
                raise LogError(f"{where}: message type {got!r}, expected {_FLOAT64_MULTIARRAY}")
            try:
                dec = self._factory.decoder_for(msg.channel.message_encoding, msg.schema)
            except Exception as e:
                raise LogError(f"{where}: cannot parse the ros2msg schema: {e}") from e
            if dec is None:
                raise LogError(
                    f"{where}: encoding {msg.channel.message_encoding!r} / "
                    f"{msg.schema.encoding!r} is not CDR / ros2msg"
                )
            self._decoders[msg.channel.id] = dec
        try:
            decoded = dec(msg.data)
            data = np.asarray(decoded.data, dtype=np.float64)
            offset = int(decoded.layout.data_offset)  # leading padding elements
        except Exception as e:
            raise LogError(f"{where}: cannot decode the CDR message: {e}") from e
        data = data[offset:]
        n = self._sizes[msg.topic]
        if data.shape != (n,):
            raise LogError(f"{where}: {data.size} values, expected {n}")
        return data

    def blocks(self) -> Iterator[_Block]:
        slots = self._slots
        n_values = len(self.schema.data_columns)
        seen: set[str] = set()
        sensor_topic = self._sensor_topic

        def exact() -> Iterator[tuple]:
            grouper = _RowGrouper(self.path, slots, n_values)
            for msg in self._msgs:
                seen.add(msg.topic)
                done = grouper.add(msg, self._decode(msg), None)
                if done is not None:
                    yield done
            done = grouper.finish()
            if done is not None:
                yield done

        def hold() -> Iterator[tuple]:
            held = np.full(n_values, np.nan)
            last_time: dict[str, int] = {}
            prev_time = -1
            pending: tuple | None = None
            for msg in self._msgs:
                seen.add(msg.topic)
                if msg.log_time < prev_time:
                    raise LogError(
                        f"{self.path}: message {msg.index} on {msg.topic}: timestamps not "
                        f"sorted: log_time {msg.log_time} ns comes after {prev_time} ns"
                    )
                if last_time.get(msg.topic) == msg.log_time:
                    raise LogError(
                        f"{self.path}: message {msg.index} on {msg.topic}: duplicate timestamp "
                        f"{msg.log_time} ns"
                    )
                if pending is not None and msg.log_time > pending[0]:
                    yield self._held_row(pending, held, slots[sensor_topic])
                    pending = None
                prev_time = last_time[msg.topic] = msg.log_time
                values = self._decode(msg)
                if msg.topic == sensor_topic:
                    pending = (msg.log_time, values, msg.index)
                else:
                    held[slots[msg.topic]] = values
            if pending is not None:
                yield self._held_row(pending, held, slots[sensor_topic])

        yield from _rows_to_blocks(exact() if self._sync == "exact" else hold())
        missing = [tp for tp in self._topic_list if tp not in seen]
        if missing:
            raise LogError(
                f"{self.path}: topics {missing} have no message; topics: {self._msgs.topics_seen()}"
            )

    def _held_row(self, pending: tuple, held: NDArray[np.float64], sl: slice) -> tuple:
        ns, values, index = pending
        row = held.copy()
        row[sl] = values
        return (ns * 1e-9, row, f"{self.path}: row at log_time {ns} ns (message {index})")


def read_ros2_mcap(
    path: PathLike,
    robot: Any,
    actuator_topic: str,
    sensor_topic: str,
    force_topics: Mapping[str, str] | None = None,
    actuators: ActuatorKind = "absolute",
    sensors: SensorKind = "resistance",
    sync: Literal["exact", "hold"] = "exact",
    chunk_rows: int = 10_000,
) -> LogReader:
    """Reads a ROS 2 MCAP log of ``std_msgs/msg/Float64MultiArray`` messages in chunks.

    Args:
        path: the MCAP file (profile ros2, CDR messages, ros2msg schemas).
        robot: an :class:`rdsr.Model` or a robot file path (names and order of the values).
        actuator_topic: topic whose ``data`` holds one value per actuator (robot order).
        sensor_topic: topic whose ``data`` holds one value per sensor (robot order).
        force_topics: optional ``{point: topic}`` with 3 values (fx, fy, fz; N, global).
        actuators, sensors: what the values are (ROS 2 logs carry no declaration).
        sync: ``"exact"``: a row is the messages sharing one log_time (a topic without a
            message there gives NaN, flagged in the status); ``"hold"``: a row per sensor
            message, with the latest actuator/force message at or before it (NaN before the
            first; superseded actuator/force messages are not rows of their own).
        chunk_rows: rows per chunk.

    ``t`` is ``log_time * 1e-9`` s (ns since the epoch for a recorded bag).
    """
    chunk_rows = _chunk_rows(chunk_rows)
    source = _Ros2Source(
        path,
        robot,
        actuator_topic,
        sensor_topic,
        dict(force_topics or {}),
        actuators,
        sensors,
        sync,
    )
    return LogReader(source, chunk_rows)
