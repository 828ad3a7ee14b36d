#!/usr/bin/env bash
# Mutation testing of gvs-core's numerical modules with cargo-mutants: every
# mutant (an operator flipped, a constant changed, a function body replaced)
# must make some test fail. Its own command, not part of CI (it takes hours
# over all modules). Installs cargo-mutants into the user's cargo bin when
# absent.
#
# Usage: scripts/mutants.sh [--quick] [extra cargo-mutants arguments]
#   default   all numerical modules (lie, basis, quadrature, kinematics,
#             lengths, statics, solver, sensitivity, estimation, inverse)
#   --quick   only quadrature.rs and lengths.rs
#   extra arguments go to cargo-mutants, after `--` to cargo test, e.g. a
#   fast test selection and one function:
#     scripts/mutants.sh --quick --re add_hessian_with -- --lib \
#         --test suite derivative_blocks:: references:: quadrature_constants::
# Results: mutants.out/ in the repository root (caught.txt, missed.txt, timeout.txt, unviable.txt).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

if ! command -v cargo-mutants >/dev/null 2>&1 && ! [ -x "${CARGO_HOME:-$HOME/.cargo}/bin/cargo-mutants" ]; then
    cargo install cargo-mutants --locked
fi
export PATH="${CARGO_HOME:-$HOME/.cargo}/bin:$PATH"
# A target directory of its own, NEVER a target directory other builds use:
# cargo hashes workspace members relative to the workspace root, so the
# mutated copy's gvs-core has the same artifact names as the original, and a
# later build there can link a mutated library without rebuilding it.
export CARGO_TARGET_DIR="${MUTANTS_TARGET_DIR:-$ROOT/target/mutants}"
# pyo3's build script needs an interpreter when the whole workspace builds.
if [ -x "$ROOT/.venv/bin/python" ]; then
    export PYO3_PYTHON="$ROOT/.venv/bin/python"
fi

SRC=crates/gvs-core/src
FILES=(lie basis quadrature kinematics lengths statics solver sensitivity estimation inverse)
if [ "${1:-}" = "--quick" ]; then
    shift
    FILES=(quadrature lengths)
fi
ARGS=()
for f in "${FILES[@]}"; do
    ARGS+=(--file "$SRC/$f.rs")
done
# Only gvs-core's tests; one job by default (the machine is shared), a
# per-mutant test timeout (s, MUTANTS_TIMEOUT, default 120) well above the
# suite's few seconds: a mutant that loops forever counts as a timeout.
exec cargo mutants --package gvs-core "${ARGS[@]}" --jobs 1 --timeout "${MUTANTS_TIMEOUT:-120}" "$@"
