"""Studies take any ``concurrent.futures.Executor``: a process pool or a Dask
cluster's executor gives results identical to the serial run.

Reference: the serial run of the same study (exact equality of every number:
each trial and case is computed independently of where and in which order it
runs, and models, estimators and solutions pickle bitwise).
"""

from __future__ import annotations

import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import distributed

import rdsr
from rdsr import basis_study, study
from rdsr.model import BASES, all_strains
from rdsr.paper import CONFIGURATIONS

ROBOT = Path(rdsr.__file__).parent / "robots" / "rdsr_2module.toml"


def _noise(executor=None) -> list[dict]:
    model = rdsr.Model.paper()
    return study.noise_study(
        model, CONFIGURATIONS["S4"], [0.0, 0.0, 2.0], "tip", ds=(2e-4, 1e-3), trials=12,
        seed=5, executor=executor, chunk_trials=5,
    )


def _basis(executor=None) -> basis_study.BasisStudy:
    text = ROBOT.read_text(encoding="utf-8")
    model = rdsr.Model.from_toml_str(text)
    cases = [
        basis_study.Case(
            "S1 none", tuple(model.actuation_from_rod_lengths(CONFIGURATIONS["S1"])), (0, 0, 0)
        ),
        basis_study.Case(
            "S7 +y", tuple(model.actuation_from_rod_lengths(CONFIGURATIONS["S7"])), (0, 2.0, 0)
        ),
    ]
    return basis_study.run(
        text, [("paper", BASES["paper"]), ("o3", all_strains(3, 8))], all_strains(4, 16), cases,
        executor=executor,
    )


def _same_rows(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert ra.keys() == rb.keys()
        for k in ra:
            x, y = ra[k], rb[k]
            if isinstance(x, float) and math.isnan(x):
                assert isinstance(y, float) and math.isnan(y), k
            else:
                assert x == y, k


def _same_study(a: basis_study.BasisStudy, b: basis_study.BasisStudy) -> None:
    assert a.compared == b.compared and a.left_out == b.left_out
    for r, s in zip(a.rows, b.rows):
        assert (r.name, r.n_dof, r.tip_error, r.sensor_error, r.failed) == (
            s.name, s.n_dof, s.tip_error, s.sensor_error, s.failed,
        )


def test_process_pool_equals_serial() -> None:
    serial_noise, serial_basis = _noise(), _basis()
    assert serial_noise[0]["failures"] == 0 and serial_noise[0]["std_zl"] > 0.0
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        _same_rows(serial_noise, _noise(pool))
        _same_study(serial_basis, _basis(pool))


def test_dask_cluster_equals_serial() -> None:
    serial_noise, serial_basis = _noise(), _basis()
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        executor = client.get_executor()
        _same_rows(serial_noise, _noise(executor))
        _same_study(serial_basis, _basis(executor))
