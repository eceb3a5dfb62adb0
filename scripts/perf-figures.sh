#!/usr/bin/env bash
# The speed figures of docs/performance.md, each printed with its command and the load.
#
#   scripts/perf-figures.sh [--quick] [BEFORE_BENCH]
#
# 1. Exp3 and Exp2 runs, loop CPU time (`cpu_time_s` of `run --json`), the shipped plant and the
#    former one (semi-implicit Euler, 20 sub-steps) interleaved in one batch: medians and ratio.
# 2. The 100-operator × 9-plant Exp2 sweep and the 1000-evaluation tune over 9 plant points, on
#    2 threads and on 1 (RAYON_NUM_THREADS): wall and user CPU (/usr/bin/time).
# 3. The criterion medians (controller step, metrics and verdict, whole Exp3). With BEFORE_BENCH,
#    a bench binary built from an earlier commit (`cargo bench --no-run` there), the same
#    benchmarks of both, interleaved, for a ratio.
# BEFORE_HANDOFF=path (a `handoff` binary built from an earlier commit) adds its runs of the
# shipped plant to batch 1, interleaved with this tree's, and its 2-thread tune to batch 2.
# Run it on an idle machine; a figure taken under load says so by the load printed beside it.
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
if [ "${1:-}" = --quick ]; then quick=1; shift; fi
before_bench=${1:-}
cargo build --release --quiet
h=target/release/handoff
load() { echo "load: $(cut -d' ' -f1-3 /proc/loadavg)"; }
former="--set plant.integrator=semi_implicit_euler --set plant.substep_s=1e-4"
runs=$([ "$quick" = 1 ] && echo 5 || echo 15)

echo "## Runs: loop CPU time, $runs each, interleaved"
load
for scenario in exp3 exp2; do
  shipped=(); old=(); earlier=()
  cpu() { python3 -c 'import json,sys; print(json.load(sys.stdin)["cpu_time_s"])'; }
  for _ in $(seq "$runs"); do
    shipped+=("$("$h" run --scenario "$scenario" --json | cpu)")
    # shellcheck disable=SC2086
    old+=("$("$h" run --scenario "$scenario" --json $former | cpu)")
    if [ -n "${BEFORE_HANDOFF:-}" ]; then earlier+=("$("$BEFORE_HANDOFF" run --scenario "$scenario" --json | cpu)"); fi
  done
  python3 - "$scenario" "${shipped[*]}" "${old[*]}" "${earlier[*]}" <<'PY'
import statistics, sys
scenario = sys.argv[1]
shipped, old, earlier = ([float(x) for x in a.split()] for a in sys.argv[2:5])
sim = {"exp3": 43.0, "exp2": 14.0}[scenario]
series = [("shipped (Verlet, 6)", shipped), ("former (Euler, 20)", old)]
if earlier:
    series.append(("BEFORE_HANDOFF, shipped plant", earlier))
for name, runs in series:
    m = statistics.median(runs)
    print(f"{scenario} {name}: median {m*1e3:.1f} ms ({sim/m:.0f}x real time), best {min(runs)*1e3:.1f} ms ({sim/min(runs):.0f}x)")
print(f"{scenario}: shipped / former = {statistics.median(shipped)/statistics.median(old):.2f}")
if earlier:
    print(f"{scenario}: this tree / BEFORE_HANDOFF = {statistics.median(shipped)/statistics.median(earlier):.2f}")
PY
done
load

grid9="--grid plant.platform.stiffness_n_per_m=3e4,5e4,8e4 --grid plant.coulomb_friction_n.z=1,2,4"
tune9="--grid plant.platform.stiffness_n_per_m=3e4,5e4,8e4 --grid operator.actions.1.force_n=14,18.5,23"
params="--param outer.alpha_transition_per_n.z=0..0.2 --param transition.duration_s=0.05..1 --param outer.damping_base_ns_per_m.z=50..600 --param outer.alpha_human_per_n.z=0..0.1 --param outer.stiffness_n_per_m.z=0..100"
budget=$([ "$quick" = 1 ] && echo 100 || echo 1000)
for threads in 2 1; do
  echo
  echo "## RAYON_NUM_THREADS=$threads"
  load
  echo "\`handoff sweep --scenario exp2 --controller proposed --operators default --samples 100 $grid9 --json\`"
  # shellcheck disable=SC2086
  RAYON_NUM_THREADS=$threads /usr/bin/time -f "  %e s wall, %U s user CPU" "$h" sweep --scenario exp2 --controller proposed \
    --operators default --samples 100 $grid9 --json > /dev/null
  echo "\`handoff tune --scenario exp2 $tune9 $params --budget $budget --stop-spread 0 --operators script\`"
  # shellcheck disable=SC2086
  RAYON_NUM_THREADS=$threads /usr/bin/time -f "  %e s wall, %U s user CPU" "$h" tune --scenario exp2 $tune9 $params \
    --budget "$budget" --stop-spread 0 --operators script --json > /tmp/perf-tune.json || [ $? -eq 3 ]
  python3 -c 'import json; d=json.load(open("/tmp/perf-tune.json")); print("  evaluations:", d["evaluations"], " worst-case cost before / after:", d["before"]["worst_cost"], "/", d["after"]["worst_cost"])' || true
  if [ -n "${BEFORE_HANDOFF:-}" ] && [ "$threads" = 2 ]; then
    echo "  the same tune with BEFORE_HANDOFF:"
    # shellcheck disable=SC2086
    RAYON_NUM_THREADS=$threads /usr/bin/time -f "  %e s wall, %U s user CPU" "$BEFORE_HANDOFF" tune --scenario exp2 $tune9 $params \
      --budget "$budget" --stop-spread 0 --operators script --json > /dev/null || [ $? -eq 3 ]
  fi
  load
done

echo
echo "## Criterion medians"
load
filter="controller step \\(proposed\\)|metrics and verdict|exp3 \\(43 s simulated\\)$"
cargo bench --locked --bench controller --no-run --quiet 2>/dev/null || true
after_bench=$(ls -t target/release/deps/controller-* | grep -v '\.d$' | head -1)
for round in 1 2; do
  for bench in ${before_bench:+"$before_bench"} "$after_bench"; do
    echo "### $bench (round $round)"
    "$bench" --bench "$filter" --warm-up-time 1 --measurement-time 4 2>&1 | grep -E "^[a-z].*|time:" | paste - - | sed 's/  */ /g'
  done
done
load
