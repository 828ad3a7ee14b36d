"""Logs of actuator and sensor readings: CSV and MCAP, read in chunks.

A log is a table of rows in strictly increasing time. Its columns, for a robot
with actuators ``rod1..rod6`` and sensors ``S1..S18`` (the robot file's names):

==================  ==========================================================
column              content
==================  ==========================================================
``t``               time, s (finite, strictly increasing)
``rod1`` ...        per actuator: its absolute reading, m (``actuators=absolute``)
                    or its length change from the straight arm, m
                    (``actuators=length_change``)
``S1`` ...          per sensor: resistance, ohm (``sensors=resistance``), strain
                    (``sensors=strain``, dimensionless) or length change, m
                    (``sensors=length_change``)
``fx_tip`` ...      optional force truth, N, global frame: the three columns
                    ``fx_<point>, fy_<point>, fz_<point>`` per point, ``<point>``
                    ``tip`` or an arc length in m (``fx_0.16``)
==================  ==========================================================

**CSV** (``write_csv``, ``read_csv``): plain CSV that ``pandas.read_csv(path)`` reads
as it is: a header row of column names, then one row per sample. What the columns
hold is in the metadata file beside it, ``<file>-metadata.json`` (the naming and
layout of W3C "CSV on the Web"): the declaration (``rdsr.format = "rdsr-log v1"``,
``robot``, ``actuators``, ``sensors``) and every column's unit
(``tableSchema.columns[].schema:unitText``)::

    run.csv                 t,rod1,rod2,rod3,rod4,rod5,rod6,S1,...,S18,fx_tip,fy_tip,fz_tip
                            0.0,0.16,0.16,0.16,0.32,0.32,0.32,101.2,...,0.0,0.0,0.0
    run.csv-metadata.json   {"@context": "http://www.w3.org/ns/csvw", "url": "run.csv",
                             "rdsr": {"format": "rdsr-log v1", "robot": "rdsr_2module",
                                      "actuators": "absolute", "sensors": "resistance", ...},
                             "tableSchema": {"columns": [{"name": "t",
                                                          "schema:unitText": "s", ...}, ...]}}

Logs of earlier versions declare themselves in comment lines before the header
(``# rdsr-log v1 actuators=absolute sensors=resistance robot=rdsr_2module``); they
are read as before (a log with both must agree). The reader's
``actuators=``/``sensors=`` arguments override the declaration. Columns may come in
any order (they are matched by name); floats are written with ``repr`` (exact round
trip); an empty cell (or ``nan``) is a missing reading. A lenient reader
(``bad_cells="nan"``) never stops on a bad row: a cell that is not a finite number
or not UTF-8, a fully quoted row, a comment line after the header, a duplicate or
unsorted timestamp are flagged (:class:`RowStatus` ``BAD_CELL``, ``BAD_TIME``) with
their reason in :attr:`LogReader.bad_cells`.

**MCAP** (``write_mcap``, ``read_mcap``; the ``mcap`` package, a dependency of
rdsr): JSON messages with JSON-schema channels ``/rdsr/actuators``
(``{"t": s, "rod1": m, ...}``), ``/rdsr/sensors`` (``{"t": s, "S1": ..., ...}``),
``/rdsr/force_truth`` (``{"t": s, "fx_tip": N, ...}``, optional) and
``/rdsr/estimate`` (estimation results, :meth:`McapLogWriter.write_estimate`). The
messages of one row share ``log_time = round(t * 1e9)`` ns; ``t`` in the message
keeps the exact float. Channel metadata carries ``format = "rdsr-log v1"``,
``robot``, ``kind``, ``unit``, ``names`` (and ``points`` for the force truth); all
channels are registered before the first message. A missing reading is ``null``.

**ROS 2** (``read_rosbag2``, alias ``read_ros2_mcap``; ``mcap-ros2-support``, a
dependency): a
bag (an MCAP file or a rosbag2 folder with ``metadata.yaml``) with named topics of
``std_msgs/msg/Float64MultiArray`` (values in robot order) or ``sensor_msgs/msg/
JointState`` (positions matched by joint name): one topic for the actuators, one for
the sensors, optionally one per force point (3 values); time is ``log_time``.

**One reader** serves all three: each source yields blocks of rows and a shared
:class:`LogReader` checks them (timestamps strictly increasing and finite, no
infinite values) and cuts them into :class:`LogData` chunks of ``chunk_rows`` rows,
so a log larger than memory is processed chunk by chunk; :func:`read_all` joins
them. Nothing is dropped or reordered: a missing reading is kept as NaN and flagged
in :attr:`LogData.status` (:class:`RowStatus`), so batch estimation can keep every
row. Bad input raises :class:`LogError` (a ``ValueError``) naming the file, the
line or message, and the column (a lenient CSV reader flags it instead). Every writer
writes to a temporary file and renames it into place when closed; an exception
inside its ``with`` block leaves an existing file as it was.

Modules: :mod:`~rdsr.logs.schema` (columns, kinds, errors, row flags),
:mod:`~rdsr.logs.data` (:class:`LogData`), :mod:`~rdsr.logs.reader` (the one reader),
:mod:`~rdsr.logs.csv_log`, :mod:`~rdsr.logs.mcap_log`, :mod:`~rdsr.logs.ros2` (the
formats) and :mod:`~rdsr.logs.formats` (a log read by its file's format).
"""

from __future__ import annotations

from rdsr.logs.csv_log import CsvLogWriter, read_csv, write_csv
from rdsr.logs.data import LogData
from rdsr.logs.formats import read_all, read_log
from rdsr.logs.mcap_log import (
    EstimateLog,
    McapLogWriter,
    read_mcap,
    read_mcap_estimates,
    write_mcap,
)
from rdsr.logs.reader import LogReader
from rdsr.logs.ros2 import read_ros2_mcap, read_rosbag2
from rdsr.logs.schema import (
    ACTUATOR_KINDS,
    SENSOR_KINDS,
    TOPIC_ACTUATORS,
    TOPIC_ESTIMATE,
    TOPIC_FORCE_TRUTH,
    TOPIC_SENSORS,
    LogError,
    LogSchema,
    RowStatus,
)

__all__ = [
    "ACTUATOR_KINDS",
    "SENSOR_KINDS",
    "TOPIC_ACTUATORS",
    "TOPIC_ESTIMATE",
    "TOPIC_FORCE_TRUTH",
    "TOPIC_SENSORS",
    "CsvLogWriter",
    "EstimateLog",
    "LogData",
    "LogError",
    "LogReader",
    "LogSchema",
    "McapLogWriter",
    "RowStatus",
    "read_all",
    "read_csv",
    "read_log",
    "read_mcap",
    "read_mcap_estimates",
    "read_ros2_mcap",
    "read_rosbag2",
    "write_csv",
    "write_mcap",
]
