#!/usr/bin/env bash
# Regenerates the tables and figures of README.md and docs/*.md.
#
# Every table that one command prints sits in the Markdown between
#   <!-- BEGIN name: handoff ARGS -->   and   <!-- END name -->
# and is rewritten in place from that command by scripts/fill-blocks.py (the same code gives the
# same tables, wall times apart). `--list` lists the blocks, `--only a,b` rewrites those alone.
#
# `--print` also reruns what cannot be rewritten mechanically and prints each command with its
# output, under the page and section it belongs to, for a human to update: the tables composed by
# hand from several sweeps (docs/results.md marks them "composed"), the tests that print their
# figures, and the sub-step study. Timings (docs/performance.md, docs/gui.md) depend on the
# machine's load and are measured with the commands given beside them, not here.
#
# Usage: scripts/readme-tables.sh [--list] [--only NAME,NAME] [--print]
#   (a few minutes on 2 cores; PROFILE=debug uses the debug build, which gives the same numbers,
#   only slower).
set -euo pipefail
cd "$(dirname "$0")/.."
profile=${PROFILE:-release}
only=""
list=0
print=0
while [ $# -gt 0 ]; do
  case "$1" in
    --only) only="$2"; shift 2 ;;
    --list) list=1; shift ;;
    --print) print=1; shift ;;
    *) echo "unknown option $1 (see the comment at the top of $0)" >&2; exit 2 ;;
  esac
done
pages=(README.md docs/*.md)
if [ "$list" = 1 ]; then
  exec python3 scripts/fill-blocks.py unused --list "${pages[@]}"
fi
if [ "$profile" = release ]; then cargo build --release --quiet; else cargo build --quiet; fi
h=./target/$profile/handoff
python3 scripts/fill-blocks.py "$h" --only "$only" "${pages[@]}"
# docs/operators.md's handover-bound table and docs/figures/handover-bound.svg.
[ -n "$only" ] || python3 scripts/handover-bound.py "$h" --write > /dev/null
[ "$print" = 1 ] || exit 0

show() {
  echo
  echo "\`handoff ${*}\`"
  echo
  "$h" "$@" || [ $? -eq 3 ]
}
free="--set plant.coulomb_friction_n.z=0.5 --set plant.static_friction_n.z=0.5"
echo "# docs/results.md, Force handed over without a bump (composed: shipped F = 4, friction-free F = 0.5)"
for gantry in "" "$free"; do
  # shellcheck disable=SC2086
  show sweep --scenario exp2 --preset presets/extended.json $gantry \
    --grid operator.release_time_s=0.1,0.3,0.5 --grid plant.platform.stiffness_n_per_m=1e4,5e4,2e5 --controller proposed
done
echo "# docs/results.md, Switch at any moment (composed)"
for p in paper extended; do
  show sweep --scenario exp1 --preset presets/$p.json --grid operator.actions.1.at_s=1.0,1.5,2.0,2.5,4.5 --controller proposed
done
show sweep --scenario exp1 --grid operator.actions.1.at_s=1.0,1.5,2.0,2.5,4.5 --controller force-position
echo "# docs/results.md, Passivity observer (composed from the energy column)"
for p in paper extended; do
  show sweep --scenario exp2 --preset presets/$p.json --grid plant.platform.stiffness_n_per_m=1e4,5e4,2e5 --controller proposed
done
echo "# docs/results.md, Unknown payload (composed from the test's lines)"
cargo test --quiet --test payload -- --nocapture 2>&1 | grep -E "kg" || true
echo "# docs/performance.md, The plant step (the sub-step study, release build)"
cargo build --release --quiet
python3 scripts/substep-convergence.py 1.25e-5 5e-5 1e-4 2e-4 2.5e-4 3.334e-4 4e-4 5e-4
