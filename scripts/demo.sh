#!/usr/bin/env bash
# Sets up (scripts/setup.sh) and runs `rdsr demo`: the paper robot in
# configurations S1..S7 of docs/method.md section 7.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
exec "$ROOT/.venv/bin/rdsr" demo "$@"
