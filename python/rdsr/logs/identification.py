"""The identification layout of a CSV log: experiments for :func:`rdsr.identify.identify`.

One row per sample, a header row of column names (plain CSV, ``pandas.read_csv`` reads it):

=====================  =====  ====================================================
column                 unit   what
=====================  =====  ====================================================
``<actuator name>``    m      absolute rod length reading (N: tendon tension), one
                              column per actuator of the robot file, all required
``<sensor name>``      m      measured sensor length change (optional; all or none;
                              an empty cell is a missing reading)
``<sensor name>_ohm``  ohm    or: measured sensor resistance (all or none, not with
                              the length columns); the robot file's calibration
                              ``{a, b, c, r0}`` turns it into a length change, and
                              its coefficients can be fitted
``fx_<p>`` ``fy_<p>``  N      a known load at point ``<p>`` (``tip`` or an arc length
``fz_<p>``                    in m, e.g. ``fx_0.25``), global (robot) frame: a weight
                              of m kg is ``m * gravity``; empty or zero = no load
``px_<p>`` ``py_<p>``  m      the measured position of point ``<p>`` in the measuring
``pz_<p>``                    device's frame (camera); empty = not measured
``load_gf``            gf     optional label of the sample's load for the per-load
                              tables (default: total load magnitude in gf)
``t``                  s      optional time (ignored)
=====================  =====  ====================================================

Any other column is an error (a misspelt name must not be silently ignored).

The same layout in MCAP (:func:`write_identification_mcap`, :func:`read_identification_mcap`):
one JSON message per sample on the topic ``/rdsr/identification``, its keys the column
names above (``null`` = an empty cell); :func:`read_identification` picks the reader
by the file suffix.
"""

from __future__ import annotations

import csv
import math
import os
import re
from typing import Any

import numpy as np

from rdsr._atomic import atomic_write, check_output
from rdsr.logs.schema import LogError, PathLike

_FORCE = re.compile(r"^f([xyz])_(.+)$")
_POS = re.compile(r"^p([xyz])_(.+)$")


def _point(label: str, length: float, where: str) -> float:
    if label == "tip":
        return length
    try:
        x = float(label)
    except ValueError:
        raise LogError(
            f"{where}: point {label!r} is neither 'tip' nor an arc length in m"
        ) from None
    if not (math.isfinite(x) and 0.0 <= x <= length + 1e-12):
        raise LogError(f"{where}: point {label!r} lies outside the backbone [0, {length}] m")
    return x


def _label(x: float, length: float) -> str:
    return "tip" if abs(x - length) < 1e-12 else repr(float(x))


def read_identification_csv(path: PathLike, model: Any) -> Any:
    """Reads an identification log for ``model`` (:class:`rdsr.Model`) into
    :class:`rdsr.identify.IdentificationData`.

    Raises:
        LogError: a missing actuator column, an unknown column, an incomplete
            ``x/y/z`` triple, a cell that is not a number, a bad point label (the
            message names the file, line and column).
    """
    p = os.fspath(path)
    with open(p, encoding="utf-8", newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise LogError(f"{p}: empty file, expected a header row")
    return _parse(rows, p, model, "line")


def _parse(rows: list[list[str]], p: str, model: Any, unit: str) -> Any:
    """The samples of ``rows`` (a header row, then one row of cells per sample; ``unit``
    names a row in messages: ``line`` or ``message``)."""
    from rdsr.identify import IdentificationData

    header = [h.strip() for h in rows[0]]
    acts, sens = list(model.actuator_names), list(model.sensor_names)
    missing = [a for a in acts if a not in header]
    if missing:
        raise LogError(f"{p}: missing actuator columns {missing} (robot {model.name!r})")
    present_s = [s for s in sens if s in header]
    ohm_cols = [f"{s}_ohm" for s in sens]
    present_r = [s for s in sens if f"{s}_ohm" in header]
    if present_r and len(present_r) != len(sens):
        raise LogError(
            f"{p}: resistance columns must be all or none; "
            f"missing {[f'{s}_ohm' for s in sens if s not in present_r]}"
        )
    if present_r and present_s:
        raise LogError(f"{p}: give sensor length columns or resistance columns (_ohm), not both")
    if present_s and len(present_s) != len(sens):
        raise LogError(
            f"{p}: sensor columns must be all or none; "
            f"missing {[s for s in sens if s not in header]}"
        )
    forces: dict[str, dict[str, int]] = {}
    positions: dict[str, dict[str, int]] = {}
    for j, h in enumerate(header):
        if h in acts or h in sens or h in ("t", "load_gf") or h in ohm_cols:
            continue
        m = _FORCE.match(h) or _POS.match(h)
        if m is None:
            raise LogError(f"{p}: unknown column {h!r} (line 1, column {j + 1})")
        (forces if h[0] == "f" else positions).setdefault(m.group(2), {})[m.group(1)] = j
    for what, d in (("force", forces), ("position", positions)):
        for lab, comps in d.items():
            if sorted(comps) != ["x", "y", "z"]:
                raise LogError(
                    f"{p}: {what} columns of point {lab!r} must be x, y and z; got {sorted(comps)}"
                )
    if not positions:
        raise LogError(f"{p}: no measured positions (columns px_<p>, py_<p>, pz_<p>)")
    length = model.length
    plabels = list(positions)
    pts = np.array([_point(lab, length, p) for lab in plabels])
    fpts = {lab: _point(lab, length, p) for lab in forces}
    n = len(rows) - 1

    def num(i: int, j: int) -> float:
        cell = rows[i][j].strip() if j < len(rows[i]) else ""
        if cell == "":
            return float("nan")
        try:
            return float(cell)
        except ValueError:
            raise LogError(
                f"{p}: {unit} {i + 1}, column {header[j]!r}: {cell!r} is not a number"
            ) from None

    readings = np.array([[num(i, header.index(a)) for a in acts] for i in range(1, n + 1)]).reshape(
        n, len(acts)
    )
    bad = np.flatnonzero(~np.all(np.isfinite(readings), axis=1))
    if bad.size:
        raise LogError(f"{p}: {unit} {bad[0] + 2}: an actuator reading is missing or not finite")
    pos = np.array(
        [[[num(i, positions[lab][c]) for c in "xyz"] for lab in plabels] for i in range(1, n + 1)]
    ).reshape(n, len(plabels), 3)
    loads = []
    for i in range(1, n + 1):
        ls = []
        for lab, comps in forces.items():
            f = np.array([num(i, comps[c]) for c in "xyz"])
            f = np.where(np.isfinite(f), f, 0.0)
            if np.any(f != 0.0):
                ls.append((fpts[lab], f))
        loads.append(ls)
    sensors = None
    if present_s:
        sensors = np.array(
            [[num(i, header.index(s)) for s in sens] for i in range(1, n + 1)]
        ).reshape(n, len(sens))
    resistances = None
    if present_r:
        resistances = np.array(
            [[num(i, header.index(f"{s}_ohm")) for s in sens] for i in range(1, n + 1)]
        ).reshape(n, len(sens))
    load_gf = None
    if "load_gf" in header:
        load_gf = np.array([num(i, header.index("load_gf")) for i in range(1, n + 1)])
    return IdentificationData(
        readings=readings,
        loads=loads,
        points_at=pts,
        positions=pos,
        sensors=sensors,
        load_gf=load_gf,
        resistances=resistances,
    )


def _table(model: Any, data: Any) -> tuple[list[str], list[list[float]]]:
    """The layout's header and one row of values (NaN = empty) per sample."""
    length = model.length
    fpoints = sorted({a for ls in data.loads for a, _ in ls})
    header = list(model.actuator_names)
    if data.sensors is not None:
        header += list(model.sensor_names)
    if data.resistances is not None:
        header += [f"{s}_ohm" for s in model.sensor_names]
    for a in fpoints:
        header += [f"f{c}_{_label(a, length)}" for c in "xyz"]
    for a in data.points_at:
        header += [f"p{c}_{_label(float(a), length)}" for c in "xyz"]
    header.append("load_gf")
    rows = []
    for i in range(len(data)):
        row = [float(v) for v in data.readings[i]]
        if data.sensors is not None:
            row += [float(v) for v in data.sensors[i]]
        if data.resistances is not None:
            row += [float(v) for v in data.resistances[i]]
        for a in fpoints:
            tot = np.zeros(3)
            for b, fv in data.loads[i]:
                if b == a:
                    tot += fv
            row += [float(v) for v in tot]
        for k in range(len(data.points_at)):
            row += [float(v) for v in data.positions[i, k]]
        row.append(float(data.load_gf[i]))
        rows.append(row)
    return header, rows


def _cell(v: float) -> str:
    return "" if not math.isfinite(v) else repr(float(v))


def write_identification_csv(path: PathLike, model: Any, data: Any, *, force: bool = False) -> None:
    """Writes ``data`` (:class:`rdsr.identify.IdentificationData`) for ``model`` in the
    identification layout, atomically (refusing to replace a file unless ``force``)."""
    check_output(path, force=force, flag="path")
    header, rows = _table(model, data)
    with atomic_write(path, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in rows:
            w.writerow([_cell(v) for v in row])


#: The MCAP topic of the identification layout: one JSON message per sample.
TOPIC_IDENTIFICATION = "/rdsr/identification"


def write_identification_mcap(
    path: PathLike, model: Any, data: Any, *, force: bool = False
) -> None:
    """Writes ``data`` as an MCAP file: one JSON message per sample on
    :data:`TOPIC_IDENTIFICATION` whose keys are the CSV layout's column names
    (``null`` = empty), log time = the sample index in ns; atomically."""
    import json

    from mcap.writer import Writer

    from rdsr.logs.schema import FORMAT

    check_output(path, force=force, flag="path")
    header, rows = _table(model, data)
    props = {h: {"type": ["number", "null"]} for h in header}
    schema = {"title": "rdsr.Identification", "type": "object", "properties": props}
    with atomic_write(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="rdsr.logs.identification")
        sid = w.register_schema("rdsr.Identification", "jsonschema", json.dumps(schema).encode())
        ch = w.register_channel(
            TOPIC_IDENTIFICATION,
            "json",
            sid,
            metadata={"format": FORMAT, "layout": "identification", "robot": str(model.name)},
        )
        for i, row in enumerate(rows):
            msg = {h: (v if math.isfinite(v) else None) for h, v in zip(header, row)}
            w.add_message(ch, log_time=i, publish_time=i, data=json.dumps(msg).encode())
        w.finish()


def read_identification_mcap(path: PathLike, model: Any) -> Any:
    """Reads an identification MCAP (:func:`write_identification_mcap`) for ``model``;
    the messages' keys are checked as the CSV columns are (the first message gives the
    columns; every message must have the same keys)."""
    import json

    from mcap.reader import make_reader

    p = os.fspath(path)
    rows: list[list[str]] = []
    header: list[str] | None = None
    try:
        with open(p, "rb") as f:
            for k, (_, _, msg) in enumerate(
                make_reader(f).iter_messages(topics=[TOPIC_IDENTIFICATION])
            ):
                obj = json.loads(msg.data)
                if not isinstance(obj, dict):
                    raise LogError(f"{p}: message {k + 1}: expected a JSON object")
                if header is None:
                    header = list(obj)
                    rows.append(header)
                if list(obj) != header:
                    raise LogError(f"{p}: message {k + 1}: keys differ from the first message's")
                rows.append(
                    [
                        "" if v is None else repr(v) if isinstance(v, float) else str(v)
                        for v in obj.values()
                    ]
                )
    except LogError:
        raise
    except Exception as e:
        raise LogError(f"{p}: not a readable identification MCAP: {e}") from None
    if header is None:
        raise LogError(f"{p}: no message on {TOPIC_IDENTIFICATION}")
    return _parse(rows, p, model, "message")


def read_identification(path: PathLike, model: Any) -> Any:
    """:func:`read_identification_csv` or :func:`read_identification_mcap` by the suffix."""
    if os.fspath(path).lower().endswith(".mcap"):
        return read_identification_mcap(path, model)
    return read_identification_csv(path, model)
