#!/usr/bin/env bash
# Reruns every command whose output is a table or figure of the README, in README order, and
# prints each command with its output. Paste the sections into the README after a change that
# alters them. Usage: scripts/readme-tables.sh > /tmp/tables.md   (takes a few minutes on 2 cores;
# PROFILE=debug uses the debug build, which gives the same numbers, only slower).
set -euo pipefail
cd "$(dirname "$0")/.."
profile=${PROFILE:-release}
if [ "$profile" = release ]; then cargo build --release --quiet; else cargo build --quiet; fi
h=./target/$profile/handoff
show() {
  echo
  echo "\`handoff ${*}\`"
  echo
  "$h" "$@" || [ $? -eq 3 ]
}
echo "## --set paths"
show params
echo "## Table I"
show table1
# The nearly friction-free gantry: Coulomb and static friction of Z at 0.5 N (Coulomb first, as
# the static level may not be below it).
free="--set plant.coulomb_friction_n.z=0.5 --set plant.static_friction_n.z=0.5"
echo "## Exp2 ablations"
for gantry in "" "$free"; do
  show sweep --scenario exp2 $gantry \
    --grid controller.inner.mode=unified,velocity_only --grid controller.outer.alpha_transition_per_n.z=0.02,0 \
    --controller proposed
  show run --scenario exp2 $gantry --controller vac
done
echo "## Eq. (4) with the lagged F_h"
for gantry in "" "$free"; do
  show sweep --scenario exp2 $gantry --grid controller.observer.lag_human_force=false,true --controller proposed --controller vac
done
echo "## Exp2 robustness grid"
show sweep --scenario exp2 --grid operator.release_time_s=0.1,0.3,0.5 \
  --grid plant.platform.stiffness_n_per_m=1e4,5e4,2e5
show sweep --scenario exp2 --grid operator.release_time_s=0.1,0.3,0.5 \
  --grid plant.platform.stiffness_n_per_m=1e4,5e4,2e5 $free
echo "## Exp1 switch time"
show sweep --scenario exp1 --grid operator.actions.1.at_s=1.0,1.5,2.0,2.5,3.0,4.5 \
  --controller proposed --controller force-position
show sweep --scenario exp1 --grid operator.actions.1.at_s=1.5,2.5,4.5 \
  --grid controller.force_position.position_bandwidth_hz=5,10,20,40 --controller force-position
echo "## Where the paper's VAC drop comes from"
show sweep --scenario exp2 --grid operator.release_time_s=0.05,0.1,0.3 \
  --grid controller.observer.bandwidth_per_s.z=10,31.4,100 $free --controller vac
echo "## Beyond the paper: a switch at any moment"
for p in paper extended; do
  show sweep --scenario exp1 --preset presets/$p.json --grid operator.actions.1.at_s=1.0,1.5,2.0,2.5,4.5 --controller proposed
done
show sweep --scenario exp1 --grid operator.actions.1.at_s=1.0,1.5,2.0,2.5,4.5 --controller force-position
echo "## Beyond the paper: the handover over the Exp2 grid"
for gantry in "" "$free"; do
  show sweep --scenario exp2 --preset presets/extended.json $gantry \
    --grid operator.release_time_s=0.1,0.3,0.5 --grid plant.platform.stiffness_n_per_m=1e4,5e4,2e5 --controller proposed
done
echo "## Beyond the paper: each extension off in turn"
show sweep --scenario exp2 --preset presets/extended.json --grid controller.inner.bumpless_transfer=1,0 --controller proposed
show sweep --scenario exp2 --preset presets/extended.json --grid controller.transition.release_feedforward=1,0 --controller proposed
show sweep --scenario exp2 --preset presets/extended.json --grid controller.observer.lag_human_force=true,false --controller proposed
show sweep --scenario exp1 --preset presets/extended.json --set operator.actions.1.at_s=1.5 \
  --grid controller.transition.stopping_deceleration_m_per_s2=5,0 --controller proposed
echo "## Payload tare and passivity (tests that print their figures)"
cargo test --quiet --test payload -- --nocapture 2>&1 | grep -E "kg" || true
echo "## Speed: the sub-step study (release build)"
cargo build --release --quiet
python3 scripts/substep-convergence.py 1.25e-5 5e-5 1e-4 2e-4 2.5e-4 3.334e-4 4e-4 5e-4
