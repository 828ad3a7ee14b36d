"""Robot files cannot crash or overflow the process (issue 8): size limits,
non-UTF-8 files and non-finite CLI output."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest

import rdsr
from rdsr.calibration import robot_sensor_rest_lengths
from rdsr.cli import main
from rdsr.model import DEFAULT_LIMITS

PAPER = resources.files("rdsr").joinpath("robots", "rdsr_2module.toml").read_text("utf-8")


def test_limits_keyword_refuses_and_admits() -> None:
    assert DEFAULT_LIMITS["max_dof"] == 1024
    with pytest.raises(rdsr.RobotFileError, match=r"18 generalised coordinates.*max_dof = 17"):
        rdsr.Model.from_toml_str(PAPER, limits={"max_dof": 17})
    assert rdsr.Model.from_toml_str(PAPER, limits={"max_dof": 18}).n_dof == 18
    with pytest.raises(ValueError, match="unknown key 'max_links'"):
        rdsr.Model.from_toml_str(PAPER, limits={"max_links": 3})


def test_non_utf8_robot_file_is_a_robot_file_error_naming_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    raw = PAPER.encode("utf-8")
    at = raw.index(b'name = "module1"')
    path.write_bytes(raw[:at] + b"\xff" + raw[at:])
    line = raw[:at].count(b"\n") + 1
    for load in (rdsr.Model.from_toml, robot_sensor_rest_lengths):
        with pytest.raises(rdsr.RobotFileError, match=r"bad\.toml: not UTF-8") as e:
            load(path)
        assert e.value.key == "<file>"
        assert e.value.line == line


def test_cli_refuses_a_non_utf8_robot_with_exit_2(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "bad.toml"
    path.write_bytes(b'name = "\xff"\n')
    code = main(["simulate", "--robot", str(path), "--actuation", "0", "--json"])
    out = capsys.readouterr()
    assert code == 2
    assert out.out == ""
    assert "not UTF-8" in out.err and len(out.err.strip().splitlines()) == 1


def test_overflowing_link_length_is_refused_before_a_solve() -> None:
    with pytest.raises(rdsr.RobotFileError, match=r"1e300") as e:
        rdsr.Model.from_toml_str(PAPER.replace("length = 0.16", "length = 1e300", 1))
    assert e.value.key.startswith("links[0]")
