#!/usr/bin/env bash
# The whole test suite, as CI runs it: set-up, Rust format/lint/tests, Python
# lint/tests. Stops at the first failure.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

step() { printf '\n==> %s\n' "$*"; }

step "setup"
scripts/setup.sh
# pyo3's build script: use the venv's interpreter for cargo too.
export PYO3_PYTHON="$ROOT/.venv/bin/python"
# Incremental caches only pay off on rebuilds; a one-shot run saves their disk.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"

step "cargo fmt --all -- --check"
cargo fmt --all -- --check

step "cargo clippy --workspace --all-targets -- -D warnings"
cargo clippy --workspace --all-targets -- -D warnings

step "cargo test --workspace"
cargo test --workspace

# gvs-core for an embedded controller: without the optional features (robot
# files, bounded estimation) the library builds and its unit tests and the
# allocation test (forward solve, tracker, warm estimate) pass.
step "cargo test -p gvs-core --no-default-features --lib --test no_alloc"
cargo test -p gvs-core --no-default-features --lib --test no_alloc

step "ruff check python tests scripts"
.venv/bin/ruff check python tests scripts

step ".venv/bin/pytest -q tests"
.venv/bin/pytest -q tests

step "all checks passed"
