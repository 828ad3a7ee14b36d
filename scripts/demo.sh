#!/usr/bin/env bash
# Sets up (scripts/setup.sh) and runs `rdsr demo`: the paper robot in
# configurations S1..S7 of docs/method.md section 7. Without arguments it writes
# out/demo/ of the checkout, replacing the files of its previous run (--force); with
# arguments they are passed on as given (rdsr demo refuses to replace files unless
# --force).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
if [[ $# -eq 0 ]]; then
    exec "$ROOT/.venv/bin/rdsr" demo --out "$ROOT/out/demo" --force
fi
exec "$ROOT/.venv/bin/rdsr" demo "$@"
