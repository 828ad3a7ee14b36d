"""ROS 2 bags (rosbag2, MCAP storage): ``Float64MultiArray`` or ``JointState`` topics.

A bag is one MCAP file (profile ros2, CDR messages, ros2msg schemas) or a rosbag2
folder: ``metadata.yaml`` (``rosbag2_bagfile_information``: ``storage_identifier:
mcap``, ``relative_file_paths``, ``topics_with_message_count``) beside its MCAP
files, read in the listed order as one log. Each topic's type says how it is read:

- ``std_msgs/msg/Float64MultiArray``: ``data[layout.data_offset:]`` holds one value
  per actuator or sensor, robot order (or fx, fy, fz for a force topic);
- ``sensor_msgs/msg/JointState`` (actuator or sensor topics): ``position[k]`` is the
  value of the joint ``name[k]``; joints are matched by name (the robot's actuator or
  sensor names, or ``joint_names``), in any order; for actuators the positions are
  rod readings (``actuators="absolute"``, m) or length changes (m).

``t`` is ``log_time * 1e-9`` s (ns since the epoch in a recorded bag).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping, Sequence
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

_JOINT_STATE = "sensor_msgs/msg/JointState"
#: Message types read from a ROS 2 bag.
ROS2_TYPES = (_FLOAT64_MULTIARRAY, _JOINT_STATE)


def bag_files(path: PathLike) -> tuple[list[str], dict[str, str]]:
    """The MCAP files of a bag, in order, and the topic types its metadata declares.

    Args:
        path: an MCAP file, or a rosbag2 folder holding ``metadata.yaml``.

    Raises:
        LogError: no such file, a folder without ``metadata.yaml``, a storage other
            than MCAP, a compressed bag, a listed file missing.
    """
    path = os.fspath(path)
    if not os.path.isdir(path):
        if not os.path.isfile(path):
            raise LogError(f"{path}: no such file or rosbag2 folder")
        return [path], {}
    meta = os.path.join(path, "metadata.yaml")
    if not os.path.isfile(meta):
        raise LogError(f"{path}: a folder without metadata.yaml is not a rosbag2 bag")
    try:
        import yaml
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError(
            "rosbag2 folders need PyYAML (a dependency of rdsr): pip install 'pyyaml>=5.1'"
        ) from None
    try:
        with open(meta, encoding="utf-8") as f:
            doc = yaml.safe_load(f)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise LogError(f"{meta}: not readable YAML: {e}") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise LogError(f"{meta}: no 'rosbag2_bagfile_information' mapping")
    storage = info.get("storage_identifier")
    if storage != "mcap":
        raise LogError(
            f"{meta}: storage_identifier {storage!r}: only MCAP bags are read "
            "(convert with: ros2 bag convert, storage_id mcap)"
        )
    compression = info.get("compression_mode") or ""
    if compression:
        raise LogError(
            f"{meta}: compression_mode {compression!r}: compressed bags are not read "
            "(MCAP's own chunk compression is; record with --storage-preset-profile instead)"
        )
    rel = info.get("relative_file_paths")
    if not rel and isinstance(info.get("files"), list):
        rel = [f.get("path") for f in info["files"] if isinstance(f, dict)]
    if not isinstance(rel, list) or not rel or not all(isinstance(r, str) for r in rel):
        raise LogError(f"{meta}: relative_file_paths: expected a list of file names, got {rel!r}")
    files = []
    for r in rel:
        full = os.path.join(path, r)
        if not os.path.isfile(full):
            raise LogError(f"{meta}: relative_file_paths: {r!r} is not in the bag folder")
        files.append(full)
    types: dict[str, str] = {}
    for entry in info.get("topics_with_message_count") or []:
        tm = entry.get("topic_metadata") if isinstance(entry, dict) else None
        if isinstance(tm, dict) and isinstance(tm.get("name"), str):
            types[tm["name"]] = str(tm.get("type"))
    return files, types


class _BagMessages:
    """The chosen topics' messages of every file of a bag, numbered across the bag."""

    def __init__(self, files: Sequence[str], topics: Sequence[str]) -> None:
        self._files = list(files)
        self._topics = list(topics)
        self._open: _McapMessages | None = None
        self._seen: set[str] = set()

    def __iter__(self) -> Iterator[_Msg]:
        n = 0
        for f in self._files:
            self._open = _McapMessages(f, self._topics)
            try:
                for msg in self._open:
                    n += 1
                    msg.index, msg.file = n, f
                    yield msg
                self._seen.update(self._open.topics_seen())
            finally:
                self._open.close()
                self._open = None

    def topics_seen(self) -> list[str]:
        if self._open is not None:
            return sorted(self._seen | set(self._open.topics_seen()))
        return sorted(self._seen)

    def close(self) -> None:
        if self._open is not None:
            self._open.close()


def _summary_types(files: Sequence[str]) -> dict[str, str] | None:
    """Topic -> schema name from the files' summaries (None if a file has none)."""
    from mcap.reader import make_reader

    out: dict[str, str] = {}
    for path in files:
        try:
            with open(path, "rb") as f:
                summary = make_reader(f).get_summary()
        except Exception:  # no usable summary (e.g. truncated): checked while reading
            return None
        if summary is None:
            return None
        for ch in summary.channels.values():
            sc = summary.schemas.get(ch.schema_id)
            out[ch.topic] = sc.name if sc is not None else ""
    return out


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
        joint_names: Mapping[str, str],
    ) -> None:
        try:
            from mcap_ros2.decoder import DecoderFactory
        except ImportError:  # pragma: no cover - depends on the environment
            raise ImportError(
                "ROS 2 logs need 'mcap-ros2-support' (a dependency of rdsr): "
                "pip install 'mcap-ros2-support>=0.5'"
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
        unknown = sorted(set(joint_names) - set(act_names) - set(sen_names))
        if unknown:
            raise ValueError(
                f"joint_names: {unknown} are not actuators or sensors of robot {name!r}"
            )
        self._slots = _slots(self.schema, actuator_topic, sensor_topic, force_topics)
        self._sensor_topic = sensor_topic
        topic_list = [actuator_topic, sensor_topic, *force_topics.values()]
        if len(set(topic_list)) != len(topic_list):
            raise ValueError(f"topics must differ: {topic_list}")
        self._topic_list = topic_list
        self._sizes = {actuator_topic: len(act_names), sensor_topic: len(sen_names)}
        self._sizes.update({tp: 3 for tp in force_topics.values()})
        # Joint names per topic (robot order) for JointState messages.
        self._joints = {
            actuator_topic: [joint_names.get(n, n) for n in act_names],
            sensor_topic: [joint_names.get(n, n) for n in sen_names],
        }
        self._force_topics = set(force_topics.values())
        self._perm: dict[tuple[str, tuple[str, ...]], NDArray[np.intp]] = {}
        self._sync = sync
        self._factory = DecoderFactory()
        self._decoders: dict[tuple[str, int], Any] = {}
        self._files, meta_types = bag_files(path)
        self._check_types(meta_types, f"{self.path}: metadata.yaml")
        types = _summary_types(self._files)
        if types is not None:
            missing = [tp for tp in topic_list if tp not in types]
            if missing:
                raise LogError(
                    f"{self.path}: topics {missing} are not in the log; topics: {sorted(types)}"
                )
            self._check_types(types, self.path)
        self._msgs = _BagMessages(self._files, topic_list)

    def _check_types(self, types: Mapping[str, str], where: str) -> None:
        for tp in self._topic_list:
            got = types.get(tp)
            if got is None:
                continue
            allowed = (_FLOAT64_MULTIARRAY,) if tp in self._force_topics else ROS2_TYPES
            if got not in allowed:
                raise LogError(
                    f"{where}: topic {tp} has type {got!r}; expected {' or '.join(allowed)}"
                )

    def close(self) -> None:
        self._msgs.close()

    def _decode(self, msg: _Msg) -> NDArray[np.float64]:
        where = f"{msg.file}: message {msg.index} on {msg.topic} (log_time {msg.log_time} ns)"
        key = (msg.file, msg.channel.id)
        dec = self._decoders.get(key)
        kind = None if msg.schema is None else msg.schema.name
        if dec is None:
            allowed = (_FLOAT64_MULTIARRAY,) if msg.topic in self._force_topics else ROS2_TYPES
            if kind not in allowed:
                raise LogError(f"{where}: message type {kind!r}, expected {' or '.join(allowed)}")
            try:
                dec = self._factory.decoder_for(msg.channel.message_encoding, msg.schema)
            except Exception as e:
                raise LogError(f"{where}: cannot parse the ros2msg schema: {e}") from e
            if dec is None:
                raise LogError(
                    f"{where}: encoding {msg.channel.message_encoding!r} / "
                    f"{msg.schema.encoding!r} is not CDR / ros2msg"
                )
            self._decoders[key] = dec
        try:
            decoded = dec(msg.data)
            if kind == _JOINT_STATE:
                names = tuple(str(n) for n in decoded.name)
                data = np.asarray(decoded.position, dtype=np.float64)
            else:
                data = np.asarray(decoded.data, dtype=np.float64)
                data = data[int(decoded.layout.data_offset) :]  # leading padding elements
        except Exception as e:
            raise LogError(f"{where}: cannot decode the CDR message: {e}") from e
        if kind == _JOINT_STATE:
            return data[self._joint_order(where, msg.topic, names, data)]
        n = self._sizes[msg.topic]
        if data.shape != (n,):
            raise LogError(f"{where}: field data: {data.size} values, expected {n}")
        return data

    def _joint_order(
        self, where: str, topic: str, names: tuple[str, ...], position: NDArray[np.float64]
    ) -> NDArray[np.intp]:
        """Indices into ``position`` of the topic's joints in robot order."""
        perm = self._perm.get((topic, names))
        if perm is not None and position.shape == (len(names),):
            return perm
        if position.shape != (len(names),):
            raise LogError(
                f"{where}: field position has {position.size} values for {len(names)} "
                f"joint names {list(names)}"
            )
        wanted = self._joints[topic]
        index: dict[str, int] = {}
        for k, n in enumerate(names):
            if n in index:
                raise LogError(f"{where}: field name: joint {n!r} appears twice")
            index[n] = k
            if n not in wanted:
                raise LogError(
                    f"{where}: field name: unknown joint name {n!r}; this topic's joints are "
                    f"{wanted} (map robot names to joints with joint_names= / --ros-joints)"
                )
        missing = [n for n in wanted if n not in index]
        if missing:
            raise LogError(f"{where}: field name: no joint {missing} (joints: {list(names)})")
        perm = np.array([index[n] for n in wanted], dtype=np.intp)
        self._perm[(topic, names)] = perm
        return perm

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


def read_rosbag2(
    path: PathLike,
    robot: Any,
    actuator_topic: str,
    sensor_topic: str,
    force_topics: Mapping[str, str] | None = None,
    actuators: ActuatorKind = "absolute",
    sensors: SensorKind = "resistance",
    sync: Literal["exact", "hold"] = "exact",
    chunk_rows: int = 10_000,
    joint_names: Mapping[str, str] | None = None,
) -> LogReader:
    """Reads a ROS 2 bag (an MCAP file or a rosbag2 folder) in chunks.

    Args:
        path: the MCAP file (profile ros2, CDR messages, ros2msg schemas), or a rosbag2
            folder with ``metadata.yaml`` and MCAP storage.
        robot: an :class:`rdsr.Model` or a robot file path (names and order of the values).
        actuator_topic: ``Float64MultiArray`` topic with one value per actuator (robot
            order), or ``JointState`` topic with one joint per actuator (by name).
        sensor_topic: the same for the sensors (``Float64MultiArray`` or ``JointState``).
        force_topics: optional ``{point: topic}`` of ``Float64MultiArray`` messages with
            3 values (fx, fy, fz; N, global frame).
        actuators, sensors: what the values are (ROS 2 logs carry no declaration):
            rod readings or length changes, m; resistances (ohm), strains or length
            changes (m).
        sync: ``"exact"``: a row is the messages sharing one log_time (a topic without a
            message there gives NaN, flagged in the status); ``"hold"``: a row per sensor
            message, with the latest actuator/force message at or before it (NaN before the
            first; superseded actuator/force messages are not rows of their own).
        chunk_rows: rows per chunk.
        joint_names: ``{robot actuator or sensor name: JointState joint name}`` where the
            two differ (default: the robot's names).

    ``t`` is ``log_time * 1e-9`` s (ns since the epoch for a recorded bag).

    Raises:
        LogError: a missing topic, a topic of another type, an unknown or missing joint
            name, an array of the wrong length, unsorted or duplicate times, a bad bag
            folder (each naming the topic, field and value).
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
        dict(joint_names or {}),
    )
    return LogReader(source, chunk_rows)


#: The former name of :func:`read_rosbag2` (same arguments).
read_ros2_mcap = read_rosbag2
