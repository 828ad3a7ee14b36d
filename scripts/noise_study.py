"""The paper's simulated noise study (docs/method.md section 7) beside its figures.

2 N along the tip's local x_l (tangential) and z_l (perpendicular) on the paper
robot in S4 and S5; uniform sensor error in [-ds, ds], ds = 0.2, 0.6, 1.0 mm;
each noisy estimate started from the zero-force solution. Prints, per case and
ds, the mean error, the standard deviation and the estimator's predicted
standard deviation of the estimated force along each local axis, the failed
trials, and the paper's reported sigma. Same as ``rdsr noise-study``.

Run with ``.venv/bin/python scripts/noise_study.py [--trials N] [--seed S] [--json]``
after ``scripts/setup.sh``; the default 100 trials per row take about 10 s on 2 cores.
Not part of the test command.
"""

from __future__ import annotations

import sys

from rdsr.cli import main

if __name__ == "__main__":
    sys.exit(main(["noise-study", *sys.argv[1:]]))
