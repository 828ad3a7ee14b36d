"""Every bad input raises the right exception, with a message naming the argument."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

import rdsr
from conftest import S1_RODS, cantilever_toml
from rdsr import _core

# ---------------------------------------------------------------- arrays ----


@pytest.mark.parametrize(
    ("actuation", "message"),
    [
        (np.zeros(5), "actuation: expected shape (6,), got (5,)"),
        (np.zeros(7), "actuation: expected shape (6,), got (7,)"),
        (np.zeros((2, 3)), "actuation: expected shape (6,), got (2, 3)"),
        (0.0, "actuation: expected shape (6,), got ()"),
        ([0, 0, float("nan"), 0, 0, 0], "actuation: entry 2 is not finite"),
        ([0, 0, 0, 0, 0, float("inf")], "actuation: entry 5 is not finite"),
    ],
)
def test_bad_actuation(paper: rdsr.Model, actuation: object, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        paper.solve(actuation)


def test_non_numeric_actuation(paper: rdsr.Model) -> None:
    with pytest.raises(ValueError, match="actuation"):
        paper.solve(["a", "b", "c", "d", "e", "f"])


def test_bad_rod_lengths(paper: rdsr.Model) -> None:
    with pytest.raises(ValueError, match=re.escape("lengths: expected shape (6,), got (5,)")):
        paper.actuation_from_rod_lengths(S1_RODS[:5])
    with pytest.raises(ValueError, match="lengths: entry 0 is not finite"):
        paper.actuation_from_rod_lengths([float("nan"), *S1_RODS[1:]])


@pytest.mark.parametrize(
    ("gravity", "message"),
    [
        ([0.0, 9.81], "gravity: expected shape (3,), got (2,)"),
        ([[0.0, 0.0, 9.81]], "gravity: expected shape (3,), got (1, 3)"),
        ([0.0, float("nan"), 9.81], "gravity: entry 1 is not finite"),
    ],
)
def test_bad_gravity(paper: rdsr.Model, gravity: object, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        paper.solve(np.zeros(6), gravity=gravity)


# ----------------------------------------------------------------- loads ----


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"at": "tip", "force": [1.0, 2.0]}, "PointForce.force: expected shape (3,), got (2,)"),
        ({"at": "tip", "force": [1.0, float("nan"), 0.0]}, "PointForce.force: entries must be"),
        (
            {"at": "tip", "force": [0.0, 0.0, 1.0], "moment": [0.0] * 4},
            "PointForce.moment: expected shape (3,), got (4,)",
        ),
        (
            {"at": "tip", "force": [0.0, 0.0, 1.0], "moment": [float("inf"), 0.0, 0.0]},
            "PointForce.moment: entries must be finite",
        ),
        ({"at": "middle", "force": [0.0, 0.0, 1.0]}, "PointForce.at: expected an arc length"),
        ({"at": float("nan"), "force": [0.0, 0.0, 1.0]}, "PointForce.at: must be a finite"),
        ({"at": None, "force": [0.0, 0.0, 1.0]}, "PointForce.at: expected an arc length"),
    ],
)
def test_bad_point_force(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        rdsr.PointForce(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("at", [0.5, -0.01, 0.338 + 1e-6])
def test_load_outside_the_backbone(paper: rdsr.Model, at: float) -> None:
    with pytest.raises(ValueError, match=r"loads.*outside the backbone \[0, 0\.33"):
        paper.solve(np.zeros(6), [rdsr.PointForce(at, [0.0, 0.0, 1.0])])


def test_load_that_is_not_a_point_force(paper: rdsr.Model) -> None:
    with pytest.raises(TypeError, match=r"loads\[1\]: expected rdsr\.PointForce, got tuple"):
        paper.solve(
            np.zeros(6), [rdsr.PointForce("tip", [0.0, 0.0, 1.0]), (0.1, [0, 0, 1], [0, 0, 0])]
        )


def test_core_checks_raw_load_tuples(paper: rdsr.Model) -> None:
    core = paper._core
    with pytest.raises(
        ValueError, match=re.escape("loads[0].force: expected shape (3,), got (2,)")
    ):
        core.solve(np.zeros(6), [(0.1, [0.0, 1.0], [0.0, 0.0, 0.0])])
    with pytest.raises(ValueError, match=re.escape("loads[0].moment: entry 0 is not finite")):
        core.solve(np.zeros(6), [(0.1, [0.0, 0.0, 1.0], [float("nan"), 0.0, 0.0])])
    with pytest.raises(ValueError, match=re.escape("loads[0].at: must be a finite number")):
        core.solve(np.zeros(6), [(float("inf"), [0.0, 0.0, 1.0], [0.0, 0.0, 0.0])])
    with pytest.raises(ValueError, match=re.escape("loads[0]: expected a tuple")):
        core.solve(np.zeros(6), [(0.1, [0.0, 0.0, 1.0])])


# ------------------------------------------------------ solution queries ----


def test_queries_outside_the_backbone(paper: rdsr.Model) -> None:
    sol = paper.solve(np.zeros(6))
    with pytest.raises(ValueError, match=r"X\[1\]: arc length 0\.5 m lies outside the backbone"):
        sol.positions([0.1, 0.5])
    with pytest.raises(ValueError, match=r"X\[0\]: arc length -0\.1 m lies outside"):
        sol.frames([-0.1])
    with pytest.raises(ValueError, match=re.escape("X: expected shape (k,), got (1, 2)")):
        sol.positions([[0.1, 0.2]])
    with pytest.raises(ValueError, match="X: entry 0 is not finite"):
        sol.positions([float("nan")])
    with pytest.raises(ValueError, match=r"x: arc length 1 m lies outside the backbone"):
        sol.jacobian(1.0)


def test_start_from_another_model(paper: rdsr.Model, cantilever: rdsr.Model) -> None:
    other = cantilever.solve([])
    with pytest.raises(ValueError, match='start: a solution of model "cantilever"'):
        paper.solve(np.zeros(6), start=other)
    with pytest.raises(TypeError, match="start"):
        paper.solve(np.zeros(6), start="not a solution")  # type: ignore[arg-type]


def test_bad_solver_options(paper: rdsr.Model) -> None:
    with pytest.raises(ValueError, match="max_iterations: must be >= 1"):
        paper.solve(np.zeros(6), max_iterations=0)
    with pytest.raises(ValueError, match="max_time_s: must be a finite number > 0"):
        paper.solve(np.zeros(6), max_time_s=-1.0)
    with pytest.raises(ValueError, match="max_time_s"):
        paper.solve(np.zeros(6), max_time_s=float("nan"))


# ----------------------------------------------------------- robot files ----


def test_unknown_top_level_key() -> None:
    text = "colour = 'red'\n" + cantilever_toml()
    with pytest.raises(rdsr.RobotFileError, match="colour: unknown field `colour`") as info:
        rdsr.Model.from_toml_str(text)
    assert isinstance(info.value, ValueError)
    assert info.value.key == "colour"
    assert info.value.line == 1
    assert f"(line {info.value.line})" in str(info.value)


def test_unknown_nested_key() -> None:
    text = cantilever_toml().replace('type = "soft"', 'type = "soft"\nstiffnes = 1.0')
    with pytest.raises(rdsr.RobotFileError, match=r"links\[0\]\.stiffnes: unknown field") as info:
        rdsr.Model.from_toml_str(text)
    assert info.value.key == "links[0].stiffnes"
    assert info.value.line == 8


def test_invalid_value_names_key_value_and_line() -> None:
    text = cantilever_toml(length=-0.5)
    with pytest.raises(rdsr.RobotFileError) as info:
        rdsr.Model.from_toml_str(text)
    message = str(info.value)
    assert "links[0].length" in message
    assert "-0.5" in message
    assert info.value.key == "links[0].length"


def test_toml_syntax_error() -> None:
    with pytest.raises(rdsr.RobotFileError, match="line 2"):
        rdsr.Model.from_toml_str('name = "x"\nlinks = [\n')


def test_missing_robot_file(tmp_path) -> None:
    with pytest.raises(FileNotFoundError):
        rdsr.Model.from_toml(tmp_path / "missing.toml")


# ------------------------------------------------------------ convergence ----


def test_unreachable_rod_lengths_raise_convergence_error(paper: rdsr.Model) -> None:
    # Rod 4 shortened by 50 % and rod 5 lengthened by 50 % (of 0.32 m): module
    # 1 is held by rods 1-3, so rod 4's path over module 2 would have to shrink
    # to nothing. The solver must give up with diagnostics, not hang.
    lengths = [0.16, 0.16, 0.16, 0.16, 0.48, 0.32]
    t0 = time.perf_counter()
    with pytest.raises(rdsr.ConvergenceError) as info:
        paper.solve(paper.actuation_from_rod_lengths(lengths))
    elapsed = time.perf_counter() - t0
    e = info.value
    assert isinstance(e, RuntimeError)
    assert elapsed < 10.0  # the core's default wall-time cap is 2 s
    assert isinstance(e.reason, str) and e.reason
    assert isinstance(e.iterations, int) and e.iterations > 0
    assert isinstance(e.residual_norm, float) and e.residual_norm > 0.0
    assert isinstance(e.elapsed_s, float) and 0.0 < e.elapsed_s < 10.0
    assert e.q.shape == (18,) and e.q.dtype == np.float64
    assert e.u.shape == (6,) and e.u.dtype == np.float64
    assert e.reason in str(e)


def test_time_cap_is_honoured(paper: rdsr.Model) -> None:
    lengths = [0.16, 0.16, 0.16, 0.16, 0.48, 0.32]
    t0 = time.perf_counter()
    with pytest.raises(rdsr.ConvergenceError):
        paper.solve(paper.actuation_from_rod_lengths(lengths), max_time_s=0.05)
    assert time.perf_counter() - t0 < 1.0


# ----------------------------------------------------------------- panics ----


def test_panic_becomes_runtime_error() -> None:
    with pytest.raises(RuntimeError, match="internal error in gvs-core: deliberate panic") as info:
        _core._panic_for_test()
    # pyo3's PanicException derives from BaseException, not RuntimeError.
    assert type(info.value) is RuntimeError
