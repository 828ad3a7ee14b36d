#!/usr/bin/env bash
# Sets up everything the project needs on a fresh machine (python3.11, pip and
# cargo present): a virtualenv in .venv with numpy, pytest, ruff, matplotlib,
# maturin, mcap/mcap-ros2-support and PyYAML (MCAP logs, ROS 2 bags), the test-only
# jsonschema, foxglove-schemas-protobuf, rosbags, selenium, dask and distributed
# (the executor tests), tqdm (progress bars), pandas (the tests read CSV
# outputs), and the rdsr package with its Rust extension (rdsr._core) built in
# release mode, installed in editable mode.
# The browser test of `rdsr view` (tests/test_view.py) needs Debian's chromium and
# chromium-driver: when either is missing and apt-get is there (as root), they are
# installed with apt-get (quiet; once, skipped when present; set RDSR_NO_APT=1 to
# skip). Without apt-get the test is skipped with a loud reason.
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
PACKAGES=("numpy" "tomlkit>=0.11" "pytest" "ruff" "matplotlib" "maturin>=1.16,<2" "mcap>=1.1" "mcap-ros2-support>=0.5"
    "pyyaml>=5.1" "jsonschema>=4.18" "foxglove-schemas-protobuf==0.4.0" "rosbags>=0.10" "selenium>=4.10"
    "dask" "distributed" "tqdm>=4.60" "pandas")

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

# Headless chromium for the browser test (Debian packages; only when missing).
if [[ "${RDSR_NO_APT:-0}" != 1 ]] && ! { command -v chromium >/dev/null 2>&1 &&
    command -v chromedriver >/dev/null 2>&1; }; then
    if command -v apt-get >/dev/null 2>&1 && [[ "$(id -u)" == 0 ]]; then
        echo "setup: installing chromium and chromium-driver (apt-get) for tests/test_view.py"
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq >/dev/null
        apt-get install -y -qq chromium chromium-driver >/dev/null
    else
        echo "setup: WARNING: chromium/chromedriver missing and apt-get unusable here:" \
            "the browser test of rdsr view will be SKIPPED" >&2
    fi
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
