#!/usr/bin/env bash
# Mutation testing of the numerical core (.cargo/mutants.toml says which files and how),
# then the counts by outcome. Extra arguments go to cargo-mutants, e.g.
#   scripts/mutants.sh                       # every mutant of the core (about 2–3 hours on 2 cores)
#   scripts/mutants.sh -f src/trigger.rs     # one file
#   scripts/mutants.sh --shard 1/4           # a quarter of them
# Results: mutants.out/ (caught.txt, missed.txt, timeout.txt, unviable.txt, outcomes.json).
set -euo pipefail
cd "$(dirname "$0")/.."
command -v cargo-mutants >/dev/null || cargo install cargo-mutants --locked
command -v cargo-nextest >/dev/null || cargo install cargo-nextest --locked
# At the lowest priority: a machine that is also used for other work stays responsive.
nice -n 19 cargo mutants "$@" || true   # exits non-zero when a mutant survives
out=mutants.out
[ -f "$out/outcomes.json" ] || { echo "no $out/outcomes.json: cargo-mutants did not run" >&2; exit 1; }
for kind in caught missed timeout unviable; do
    printf '%-9s %s\n' "$kind" "$( [ -f "$out/$kind.txt" ] && wc -l < "$out/$kind.txt" || echo 0)"
done
if [ -s "$out/missed.txt" ]; then
    echo; echo "missed (each must be killed by a test or justified in guide/src/testing.md):"
    cat "$out/missed.txt"
fi
