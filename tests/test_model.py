"""Model loading and properties."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

import rdsr
from rdsr import _core


def test_paper_robot_properties(paper: rdsr.Model) -> None:
    # docs/method.md section 7: two 160 mm modules and an 18 mm connector, 6 rods,
    # 18 sensor pieces, the paper's 18-DOF basis, hanging arm (gravity along +x).
    assert paper.name == "rdsr_2module"
    assert paper.n_dof == 18
    assert paper.length == pytest.approx(0.338, abs=1e-12)
    assert paper.actuator_names == [f"rod{k}" for k in range(1, 7)]
    assert paper.actuator_controls == ["length"] * 6
    assert paper.sensor_names == [f"S{k}" for k in range(1, 19)]
    np.testing.assert_allclose(paper.actuator_nominal_lengths, [0.16] * 3 + [0.32] * 3)
    g = paper.gravity
    assert isinstance(g, np.ndarray) and g.shape == (3,) and g.dtype == np.float64
    np.testing.assert_allclose(g, [9.81, 0.0, 0.0])
    assert "rdsr_2module" in repr(paper)


def test_from_toml_path_and_text_agree(tmp_path) -> None:
    text = resources.files("rdsr").joinpath("robots", "rdsr_2module.toml").read_text()
    path = tmp_path / "robot.toml"
    path.write_text(text)
    a = rdsr.Model.from_toml(path)
    b = rdsr.Model.from_toml(str(path))
    c = rdsr.Model.from_toml_str(text)
    for m in (a, b, c):
        assert (m.name, m.n_dof, m.length) == ("rdsr_2module", 18, pytest.approx(0.338))


@pytest.mark.parametrize("name", ["rdsr_2module", "rdsr_1module", "tendon_3"])
def test_bundled_robots_load(name: str) -> None:
    path = resources.files("rdsr").joinpath("robots", f"{name}.toml")
    if not path.is_file():
        pytest.skip(f"{name}.toml not bundled yet")
    model = rdsr.Model.from_toml_str(path.read_text())
    assert model.name == name
    assert model.n_dof > 0
    assert len(model.actuator_controls) == len(model.actuator_names)
    assert set(model.actuator_controls) <= {"length", "force"}


def test_cantilever_properties(cantilever: rdsr.Model) -> None:
    assert cantilever.name == "cantilever"
    assert cantilever.n_dof == 4  # bend_z of order 3: four Legendre coefficients
    assert cantilever.length == pytest.approx(0.5)
    assert cantilever.actuator_names == []
    assert cantilever.sensor_names == []
    np.testing.assert_array_equal(cantilever.gravity, np.zeros(3))


def test_public_api() -> None:
    assert set(rdsr.__all__) >= {
        "Model",
        "PointForce",
        "StaticSolution",
        "RobotFileError",
        "ConvergenceError",
    }
    assert rdsr.StaticSolution is _core.StaticSolution
    assert issubclass(rdsr.RobotFileError, ValueError)
    assert issubclass(rdsr.ConvergenceError, RuntimeError)
    assert isinstance(rdsr.__version__, str)


def test_model_wraps_only_core_models() -> None:
    with pytest.raises(TypeError, match=r"Model\.paper"):
        rdsr.Model("not a model")  # type: ignore[arg-type]
