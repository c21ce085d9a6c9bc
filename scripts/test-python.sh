#!/usr/bin/env bash
# The Python package (SPEC 14) as a user gets it: a fresh virtual environment, the README's
# install line (`pip install .`), then pytest (python/tests: bit-identity with the CLI,
# NumPy precoders inside the Rust loop, Ctrl-C, errors, the type stubs against the module
# with mypy's stubtest; pandas, xarray and tqdm installed, so their tests run, and hidden
# where a test checks the package without them), the channel traces numpy writes and reads
# (tests/trace_numpy.rs), every Python block of the README and the guide, and the
# quickstart and own-precoder examples.
#
#   scripts/test-python.sh      (EVENTMIMO_VENV=DIR keeps the environment elsewhere)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
start=$(date +%s)
log() { printf '[python %4ss] %s\n' "$(( $(date +%s) - start ))" "$*" >&2; }

VENV=${EVENTMIMO_VENV:-$ROOT/target/python-venv}
MARK=.eventmimo-test-venv
# Only ever a folder this script made (it leaves a mark) is removed.
if [ -e "$VENV" ]; then
    [ -f "$VENV/$MARK" ] || { echo "test-python.sh: $VENV exists and is not this script's; choose another EVENTMIMO_VENV" >&2; exit 1; }
    rm -rf "$VENV"
fi
log "a fresh virtual environment in $VENV"
python3 -m venv "$VENV" || { echo "test-python.sh: python3 -m venv failed (Debian: apt-get install python3-venv)" >&2; exit 1; }
touch "$VENV/$MARK"
PY=$VENV/bin/python
"$PY" -m pip install -q --upgrade pip
"$PY" -m pip install -q pytest mypy pandas xarray tqdm matplotlib

log "pip install . (the README's line)"
"$PY" -m pip install -q .

cargo build --release -q
export EVENTMIMO_BIN=$ROOT/target/release/eventmimo
log "pytest"
# From outside the source tree, so that `import eventmimo` is the installed package.
(cd "$VENV" && "$PY" -m pytest -q -p no:cacheprovider "$ROOT/python/tests")

log "channel traces and numpy (tests/trace_numpy.rs), with this environment's numpy"
EVENTMIMO_PYTHON=$PY cargo test --release -q --test trace_numpy

out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
log "the Python blocks of the README and the guide"
python3 scripts/check-guide.py --python-blocks "$out/blocks" >/dev/null
for block in "$out"/blocks/*.py; do
    (cd "$VENV" && "$PY" "$block" >/dev/null) ||
        { echo "test-python.sh: the block $(basename "$block" .py) (FILE_N: the Nth python block of FILE) fails" >&2; exit 1; }
done

# The README shows the figure its second block writes: it must be that block's, byte for byte.
cmp -s "$VENV/results/strongest/fig3a_snr_deviation.png" guide/src/images/own_precoder_fig3a.png ||
    { echo "test-python.sh: the README's own-precoder figure is not what its block draws (rerun the block and copy results/strongest/fig3a_snr_deviation.png to guide/src/images/own_precoder_fig3a.png)" >&2; exit 1; }

log "examples/python/quickstart.py"
(cd "$VENV" && "$PY" "$ROOT/examples/python/quickstart.py" --runs 8 --out "$out" >/dev/null)
[ -s "$out/fig3a.png" ] || { echo "test-python.sh: the quickstart wrote no figure" >&2; exit 1; }

log "examples/python/own_precoder.py (a NumPy F* in the whole experiment; it checks 1e-12 itself)"
(cd "$VENV" && "$PY" "$ROOT/examples/python/own_precoder.py" --runs 4 --out "$out/own" >/dev/null)
[ -s "$out/own/fig3a_snr_deviation.png" ] && grep -q numpy_f_star "$out/own/report.md" ||
    { echo "test-python.sh: own_precoder.py wrote no figure or report" >&2; exit 1; }
log "passed"
