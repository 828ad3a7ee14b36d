"""The paper's sensitivity results reproduced on the bundled paper robot.

Table II (tip ellipsoids of S1-S3 in the paper, locked and exact variants
beside the paper's eigenvalues, with a unit-free comparison), locked against
exact with and without gravity, the six tangential-study configurations
(lambda_xl, percentage change, dS of a 2 N tangential tip force beside the
paper's lambda_xl) and the S4/S5 check (angles between the local tangent and
nu_1, nu_3); writes the report to docs/reproduction.md and the figures (the
paper's Figs. 4, 5, 10 and dS sweeps) to docs/figures/. Same as
``rdsr reproduce --force``: it regenerates the committed report, replacing it.

Run with ``.venv/bin/python scripts/reproduce_paper.py [--output-dir DIR] [--no-figures]``
after ``scripts/setup.sh`` (about 10 s on 2 cores). Not part of the test command.
"""

from __future__ import annotations

import sys

from rdsr.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", "--force", *sys.argv[1:]]))
