#!/usr/bin/env bash
# Builds the rdsr wheel a package index accepts and proves it installs and runs:
#
#   1. a build virtualenv (.venv-wheel) with maturin, ziglang and auditwheel from PyPI;
#   2. `maturin build --release --strip --zig --compatibility manylinux2014`: one abi3
#      wheel (CPython >= 3.9) linked by zig against glibc 2.17 symbols, binary stripped;
#   3. `auditwheel show`: the wheel must be consistent with manylinux_2_17 (manylinux2014)
#      and carry that tag; the report is saved beside the wheel;
#   4. the wheel's contents: robot files with the same bytes as the source copies (read
#      through any symlink), py.typed, the type stub, both license texts, no debug symbols;
#   5. a fresh virtualenv outside the checkout: `pip install` the wheel (without the
#      `plot` extra), `rdsr demo` in a temporary folder (must exit 0 and say in one line
#      how to get the plots), a smoke test (import, solve, estimate); then the `plot`
#      extra and `rdsr demo` again, which must write the plots.
#
# Output: the wheel and auditwheel-show.txt in $RDSR_WHEEL_DIR (default
# $CARGO_TARGET_DIR/wheels, else target/wheels). Needs python3.11 (or RDSR_PYTHON),
# cargo, and PyPI for the build tools and the wheel's dependencies. Not part of CI: the
# release build from scratch took 12.6 min on a loaded 2-core machine (93 s in all when
# cached); run it before publishing.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
PY="${RDSR_PYTHON:-}"
if [[ -z "$PY" ]]; then
    if command -v python3.11 >/dev/null 2>&1; then PY=python3.11; else PY=python3; fi
fi
TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
OUT="${RDSR_WHEEL_DIR:-$TARGET_DIR/wheels}"
BUILD_VENV="$ROOT/.venv-wheel"
BUILD_TOOLS=("maturin>=1.16,<2" "ziglang==0.15.2" "auditwheel>=6.1,<7")
WORK="$(mktemp -d "${TMPDIR:-/tmp}/rdsr-wheel.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT
T0=$SECONDS

step() { printf '\n==> [%4ds] %s\n' "$((SECONDS - T0))" "$*"; }
fail() {
    echo "build_wheel: FAILED: $*" >&2
    exit 1
}

step "build tools: ${BUILD_TOOLS[*]}"
[[ -x "$BUILD_VENV/bin/python" ]] || "$PY" -m venv "$BUILD_VENV"
"$BUILD_VENV/bin/python" -m pip install --quiet --disable-pip-version-check "${BUILD_TOOLS[@]}"
export PATH="$BUILD_VENV/bin:$PATH"
maturin --version
echo "zig $(python -m ziglang version)"

step "maturin build --release --strip --zig --compatibility manylinux2014"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
maturin build --release --strip --zig --compatibility manylinux2014 \
    --interpreter "$BUILD_VENV/bin/python" --out "$WORK/dist"
shopt -s nullglob
wheels=("$WORK"/dist/rdsr-*.whl)
[[ ${#wheels[@]} -eq 1 ]] || fail "expected one wheel, maturin wrote ${#wheels[@]}"
NAME="$(basename "${wheels[0]}")"
WHEEL="$OUT/$NAME"
mv -f "${wheels[0]}" "$WHEEL"
echo "wheel: $NAME ($(stat -c %s "$WHEEL") bytes, $(du -h "$WHEEL" | cut -f1))"
[[ "$NAME" == *-cp39-abi3-*manylinux_2_17_x86_64* || "$NAME" == *-cp39-abi3-*manylinux2014_x86_64* ]] ||
    fail "$NAME is not a cp39-abi3 manylinux2014 (manylinux_2_17) wheel"

step "auditwheel show"
auditwheel show "$WHEEL" | tee "$OUT/auditwheel-show.txt"
grep -Eq '"manylinux_2_17_x86_64"' "$OUT/auditwheel-show.txt" ||
    fail "auditwheel does not find the wheel consistent with manylinux_2_17_x86_64"

step "wheel contents"
unzip -l "$WHEEL" >"$WORK/listing.txt"
for member in rdsr/py.typed rdsr/_core.pyi rdsr/__init__.py; do
    grep -q " $member\$" "$WORK/listing.txt" || fail "$member is missing from the wheel"
done
grep -Eq ' rdsr/_core\.abi3\.so$' "$WORK/listing.txt" || fail "rdsr/_core.abi3.so is missing"
unzip -p "$WHEEL" "rdsr-*.dist-info/METADATA" | grep -qx 'License-Expression: MIT OR Apache-2.0' ||
    fail "METADATA lacks License-Expression: MIT OR Apache-2.0"
for lic in LICENSE-MIT LICENSE-APACHE; do
    grep -Eq "\.dist-info/licenses/$lic\$" "$WORK/listing.txt" || fail "$lic is missing"
done
# Robot files: the wheel must hold their contents, never a link (the source copies
# may be symlinks to the Rust crate's files).
for robot in python/rdsr/robots/*.toml; do
    member="rdsr/robots/$(basename "$robot")"
    unzip -p "$WHEEL" "$member" >"$WORK/robot.toml" || fail "$member is missing"
    cmp -s "$WORK/robot.toml" "$(readlink -f "$robot")" ||
        fail "$member differs from $robot (resolved: $(readlink -f "$robot"))"
    link=""
    [[ -L "$robot" ]] && link=", a symlink to $(readlink "$robot")"
    echo "$member: $(wc -c <"$WORK/robot.toml") bytes ($(grep -m1 '^name' "$WORK/robot.toml")), same as $robot$link"
done
unzip -p "$WHEEL" rdsr/_core.abi3.so >"$WORK/_core.so"
python - "$WORK/_core.so" <<'EOF'
import sys

from elftools.elf.elffile import ELFFile

with open(sys.argv[1], "rb") as f:
    elf = ELFFile(f)
    sections = {s.name for s in elf.iter_sections()}
    glibc = sorted(
        {
            v.name
            for s in elf.iter_sections()
            if s.name == ".gnu.version_r"
            for _, aux in s.iter_versions()
            for v in aux
            if v.name.startswith("GLIBC_")
        },
        key=lambda n: tuple(int(p) for p in n[6:].split(".")),
    )
debug = sorted(n for n in sections if n == ".symtab" or n.startswith(".debug"))
print(f"_core.abi3.so: symbol/debug sections {debug or 'none (stripped)'}; newest {glibc[-1]}")
sys.exit(1 if debug else 0)
EOF

step "fresh virtualenv outside the checkout: pip install $NAME (no plot extra)"
"$PY" -m venv "$WORK/venv"
VPY="$WORK/venv/bin/python"
"$VPY" -m pip install --quiet --disable-pip-version-check "$WHEEL"
"$VPY" -m pip list --disable-pip-version-check 2>/dev/null | grep -Ei '^(rdsr|numpy|mcap|mcap-ros2-support|matplotlib) '
cd "$WORK"
"$VPY" -c "import importlib.util, sys; sys.exit(importlib.util.find_spec('matplotlib') is not None)" ||
    fail "matplotlib is installed without the plot extra"

step "rdsr demo (without matplotlib)"
"$WORK/venv/bin/rdsr" demo --out "$WORK/demo" >"$WORK/demo.out" 2>"$WORK/demo.err" ||
    fail "rdsr demo exited $? (stderr: $(cat "$WORK/demo.err"))"
cat "$WORK/demo.out" "$WORK/demo.err"
[[ "$(wc -l <"$WORK/demo.err")" -eq 1 ]] && grep -q "pip install 'rdsr\[plot\]'" "$WORK/demo.err" ||
    fail "rdsr demo without matplotlib must print one line naming pip install 'rdsr[plot]'"
for f in trajectory_log.mcap trajectory_estimates.mcap; do
    [[ -s "$WORK/demo/$f" ]] || fail "rdsr demo did not write $f"
done
grep -q "rows 30, failures 0" "$WORK/demo.out" || fail "rdsr demo did not estimate all 30 rows"

step "smoke test: import, solve, estimate"
"$VPY" - <<'EOF'
import numpy as np

import rdsr
from rdsr.plot_support import PlotsUnavailable

model = rdsr.Model.paper()
act = model.actuation_from_rod_lengths([0.15, 0.16, 0.16, 0.29, 0.32, 0.29])
force = np.array([0.0, 0.0, -2.0])
sol = model.solve(act, loads=[rdsr.PointForce("tip", force)])
assert sol.converged and sol.stable, sol
e = rdsr.Estimator(model, force_points=("tip",)).estimate(sol.actuator_lengths, sol.sensor_lengths)
err = float(np.max(np.abs(e.forces[0] - force)))
assert e.status == "ok" and err < 1e-6, (e.status, err)
try:
    import rdsr.plots  # noqa: F401
except PlotsUnavailable as exc:
    print(f"import rdsr.plots: PlotsUnavailable: {exc}")
else:
    raise AssertionError("rdsr.plots imported without matplotlib")
print(f"rdsr {rdsr.__version__}: tip {sol.tip_position} m, estimated {e.forces[0]} N, "
      f"error {err:.1e} N, status {e.status}")
EOF

step "pip install '$NAME[plot]', rdsr demo with plots"
"$VPY" -m pip install --quiet --disable-pip-version-check "$WHEEL[plot]"
"$WORK/venv/bin/rdsr" demo --out "$WORK/demo-plots" >"$WORK/demo2.out" 2>"$WORK/demo2.err" ||
    fail "rdsr demo with the plot extra exited $?"
[[ ! -s "$WORK/demo2.err" ]] || fail "rdsr demo with the plot extra printed: $(cat "$WORK/demo2.err")"
for f in shape_first_point.png shape_last_point.png trajectory_forces.png; do
    [[ -s "$WORK/demo-plots/$f" ]] || fail "rdsr demo did not write $f"
done
ls -l "$WORK/demo-plots"

step "done: $WHEEL ($(du -h "$WHEEL" | cut -f1)) in $((SECONDS - T0)) s"
