"""Benchmark of ``rdsr.parallel_logs.estimate_logs``: several logs with one worker
against one worker per core.

Writes ``--logs`` synthetic resistance logs of ``--rows`` rows each (the paper robot
near configuration S7, tip forces, as the tests' synthetic logs), estimates them
``--repeats`` times with ``jobs=1`` (one after another, in this process) and with
``jobs=<cores>`` (worker processes, spawn start: the time includes starting them),
and prints the median wall time of each and the speed-up. Not a test (no timed
assertion); run by hand on an idle machine:

    .venv/bin/python scripts/bench_parallel_logs.py [--logs 4] [--rows 2000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--logs", type=int, default=4)
    p.add_argument("--rows", type=int, default=2000)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()

    import numpy as np

    import rdsr
    from rdsr import logs
    from rdsr.logs import LogData
    from rdsr.parallel_logs import default_jobs, estimate_logs
    from synthetic_logs import synthetic_log

    model = rdsr.Model.paper()
    data, cal = synthetic_log(model, 50)
    cores = default_jobs()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        paths = []
        for k in range(args.logs):
            idx = (np.arange(args.rows) + 7 * k) % len(data)
            tiled = LogData(
                data.schema,
                np.arange(args.rows) * 0.01,
                data.actuators[idx],
                data.sensors[idx],
                data.forces[idx],
            )
            path = folder / f"log{k}.csv"
            logs.write_csv(path, tiled)
            paths.append(path)
        times: dict[int, list[float]] = {1: [], cores: []}
        for rep in range(args.repeats):
            for jobs in times:
                outs = [folder / f"out_{jobs}_{rep}_{k}.csv" for k in range(args.logs)]
                t0 = time.perf_counter()
                results = estimate_logs(model, paths, outs, jobs=jobs, calibration=cal)
                times[jobs].append(time.perf_counter() - t0)
                bad = [r for r in results if not r.ok or r.summary.failures]  # type: ignore[union-attr]
                if bad:
                    print(f"failed logs: {bad}", file=sys.stderr)
                    return 1
    rows = args.logs * args.rows
    t1, tn = statistics.median(times[1]), statistics.median(times[cores])
    print(f"{args.logs} logs x {args.rows} rows (paper robot, tip force), {cores} cores")
    print(f"  jobs=1      median {t1:.2f} s  ({rows / t1:.0f} rows/s)")
    print(f"  jobs={cores:<6} median {tn:.2f} s  ({rows / tn:.0f} rows/s)")
    print(f"  speed-up {t1 / tn:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
