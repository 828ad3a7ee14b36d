"""The README's code cannot rot: every ```python block is a complete program that runs
as is (a subprocess in an empty folder, exit status 0, nothing on stderr), every
```toml block is a robot file that loads, and the test command it names is the one CI
runs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import rdsr

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
FENCE = re.compile(r"^```(\w+)\n(.*?)^```$", re.MULTILINE | re.DOTALL)


def blocks(language: str) -> list[str]:
    return [body for lang, body in FENCE.findall(README) if lang == language]


PYTHON_BLOCKS = blocks("python")


def test_the_readme_has_its_python_blocks() -> None:
    # The API tour, estimation, and sensitivity/calibration/logs.
    assert len(PYTHON_BLOCKS) >= 3


@pytest.mark.parametrize("index", range(len(PYTHON_BLOCKS)))
def test_python_block_runs(index: int, tmp_path: Path) -> None:
    program = tmp_path / f"readme_block_{index}.py"
    program.write_text(PYTHON_BLOCKS[index], encoding="utf-8")
    proc = subprocess.run(
        [sys.executable, str(program)], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, f"block {index}:\n{PYTHON_BLOCKS[index]}\n{proc.stderr}"
    assert proc.stderr == "", proc.stderr
    assert proc.stdout.strip(), "a README program that prints nothing shows nothing"


def test_toml_blocks_are_robot_files_that_load() -> None:
    found = blocks("toml")
    assert found
    for text in found:
        model = rdsr.Model.from_toml_str(text)
        sol = model.solve([0.0] * model.n_actuators)
        assert sol.converged


def test_the_readme_test_command_is_the_one_ci_runs() -> None:
    # The README names scripts/test.sh as the command that runs every test, and CI runs it.
    assert re.search(r"^scripts/test\.sh\s+# every test", README, re.MULTILINE)
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert re.search(r"^exec bash scripts/test\.sh$", ci, re.MULTILINE), ci


def test_the_readme_says_how_to_pip_install() -> None:
    for command in (
        "pip install .",
        "pip install 'rdsr[plot]'",
        "pip install rdsr-0.1.0-cp39-abi3",
    ):
        assert command in README, command
