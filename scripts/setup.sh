#!/usr/bin/env bash
# Sets up everything the project needs on a fresh machine (python3.11, pip and
# cargo present): a virtualenv in .venv with numpy, pytest, ruff, matplotlib,
# maturin, mcap/mcap-ros2-support (MCAP logs), tqdm (progress bars) and pandas (the
# tests read the CSV outputs with pandas.read_csv), and the rdsr package with its
# Rust extension (rdsr._core) built in release mode and installed in editable mode.
#
# Idempotent and quick when already done: packages are reinstalled only when
# the list below changes, the extension is rebuilt only when a Rust source,
# Cargo manifest/lock or pyproject.toml changed since the last build.
#
# Environment: RDSR_PYTHON (interpreter to create the venv with; default python3.11,
# else python3), RDSR_FORCE_BUILD=1 to rebuild regardless.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="$ROOT/.venv"
PACKAGES=("numpy" "pytest" "ruff" "matplotlib" "maturin>=1.16,<2" "mcap>=1.1" "mcap-ros2-support>=0.5"
    "tqdm>=4.60" "pandas")

if [[ ! -x "$VENV/bin/python" ]]; then
    PY="${RDSR_PYTHON:-}"
    if [[ -z "$PY" ]]; then
        if command -v python3.11 >/dev/null 2>&1; then PY=python3.11; else PY=python3; fi
    fi
    echo "setup: creating $VENV with $PY"
    "$PY" -m venv "$VENV"
fi
VPY="$VENV/bin/python"

deps_stamp="$VENV/.rdsr-deps"
want_deps="$(printf '%s\n' "${PACKAGES[@]}")"
if [[ ! -f "$deps_stamp" || "$(cat "$deps_stamp")" != "$want_deps" ]]; then
    echo "setup: installing ${PACKAGES[*]}"
    "$VPY" -m pip install --quiet --disable-pip-version-check "${PACKAGES[@]}"
    printf '%s\n' "$want_deps" >"$deps_stamp"
fi

# Fingerprint of everything the extension is built from.
fingerprint() {
    {
        find crates -type f \( -name '*.rs' -o -name 'Cargo.toml' \) -not -path '*/target/*' -print0 |
            LC_ALL=C sort -z | xargs -0 sha256sum
        sha256sum Cargo.toml Cargo.lock pyproject.toml
    } | sha256sum | cut -d' ' -f1
}
build_stamp="$VENV/.rdsr-build"
want_build="$(fingerprint)"
if [[ "${RDSR_FORCE_BUILD:-0}" != 1 && -f "$build_stamp" && "$(cat "$build_stamp")" == "$want_build" ]] &&
    "$VPY" -c "import rdsr._core" >/dev/null 2>&1 && [[ -x "$VENV/bin/rdsr" ]]; then
    echo "setup: up to date (.venv, rdsr._core)"
    exit 0
fi
echo "setup: building rdsr._core (maturin develop --release)"
(
    export VIRTUAL_ENV="$VENV"
    export PATH="$VENV/bin:$PATH"
    maturin develop --release --quiet
)
"$VPY" -c "import rdsr, rdsr._core; print('setup: rdsr', rdsr.__version__, 'installed')"
printf '%s\n' "$want_build" >"$build_stamp"
