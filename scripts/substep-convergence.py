#!/usr/bin/env python3
"""How far the plant's sub-step moves Handoff's results: every run of Exp1-3 with the proposed
scheme and both baselines, at each plant step given, against a reference run at a fine step.

Two measures, each against the reference:
  * metrics: the largest change of a first-transition metric (settled force, drop, overshoot,
    settling time, position overshoot; truth and estimate), in % of the scales of
    tests/table1.rs (1 % of the settled force, of max(overshoot, 1 N), of max(settling, 0.1 s),
    of max(position overshoot, 0.1 mm));
  * traces: the RMS difference of the true Z position (um) and of the true Z contact force (N)
    over the whole run, the worst of Exp2 and Exp3 with the proposed scheme and VAC.

Usage: scripts/substep-convergence.py [--reference H] [--integrator NAME] H1 H2 ...
  (plant.substep_s values, s; NAME sets plant.integrator of the compared runs, not the reference's)
Needs a release build (cargo build --release); takes a minute or two.
"""
import csv
import json
import math
import os
import subprocess
import sys
import tempfile

BINARY = os.environ.get('HANDOFF_BINARY', os.path.join(os.path.dirname(__file__), '..', 'target', 'release', 'handoff'))
CASES = [(s, c) for s in ("exp1", "exp2", "exp3") for c in ("proposed", "vac", "force-position")]
TRACE_CASES = [(s, c) for s in ("exp2", "exp3") for c in ("proposed", "vac")]
TRACES = {"x_true_z [m]": 1e6, "F_en_true_z [N]": 1.0}


def run(scenario, controller, step_s, csv_path=None, integrator=None):
    command = [BINARY, "run", "--scenario", scenario, "--controller", controller, "--json",
               "--set", f"plant.substep_s={step_s}"]
    if integrator:
        command += ["--set", f"plant.integrator={integrator}"]
    if csv_path:
        command += ["--csv", csv_path]
    done = subprocess.run(command, capture_output=True, text=True)
    # 3 (not stable) and 4 (stable, off target) are verdicts, not failures of the command.
    if done.returncode not in (0, 3, 4):
        raise subprocess.CalledProcessError(done.returncode, command, done.stdout, done.stderr)
    return json.loads(done.stdout)


def metric_changes(a, b):
    """Largest change of a first-transition metric of run a against run b, in % of its scale."""
    worst = 0.0
    for source in ("transitions", "transitions_estimated"):
        for ta, tb in zip(a[source], b[source]):
            scales = {
                "settled_force_n": tb["settled_force_n"] or 1.0,
                "force_drop_n": tb["settled_force_n"] or 1.0,
                "force_overshoot_n": max(tb["force_overshoot_n"] or 0.0, 1.0),
                "settling_time_s": max(tb["settling_time_s"] or 0.0, 0.1),
                "position_overshoot_mm": max(tb["position_overshoot_mm"] or 0.0, 0.1),
            }
            for key, scale in scales.items():
                x, y = ta[key], tb[key]
                if x is None or y is None:
                    change = 0.0 if x == y else math.inf
                else:
                    change = abs(x - y) / (0.01 * scale)
                worst = max(worst, change)
    return worst


def trace(path):
    with open(path) as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    return {column: [float(r[column]) * unit for r in rows] for column, unit in TRACES.items()}


def rms_difference(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)) / len(a))


def main(args):
    reference_s, integrator = 2.5e-5, None
    while args[:1] in (["--reference"], ["--integrator"]):
        if args[0] == "--reference":
            reference_s = float(args[1])
        else:
            integrator = args[1]
        args = args[2:]
    steps = [float(h) for h in args]
    with tempfile.TemporaryDirectory() as tmp:
        def traced(scenario, controller, step_s, integrator=None):
            path = os.path.join(tmp, f"{scenario}-{controller}-{step_s}.csv")
            summary = run(scenario, controller, step_s, path, integrator)
            return summary, trace(path)
        reference = {case: traced(*case, reference_s) for case in CASES}
        sample_s = 0.002
        print(f"Compared runs: plant.integrator = {integrator or 'the scenario default'}. "
              f"Reference: plant.substep_s = {reference_s} s. Metric changes in % of the "
              "tests/table1.rs scales; trace RMS over the whole run, worst of Exp2/Exp3 x proposed/vac.")
        print()
        print("| plant.substep_s (sub-steps a 2 ms sample) | " + " | ".join(f"{s} {c}" for s, c in CASES)
              + " | Z position RMS [um] | Z contact force RMS [N] | verdicts as the reference |")
        print("|---" * (len(CASES) + 4) + "|")
        for step_s in steps:
            cells, same_verdicts = [], True
            position_rms = force_rms = 0.0
            for case in CASES:
                summary, traces = traced(*case, step_s, integrator)
                ref_summary, ref_traces = reference[case]
                cells.append(f"{metric_changes(summary, ref_summary):.2f}")
                same_verdicts &= (summary["stable"], summary["reasons"]) == (ref_summary["stable"], ref_summary["reasons"])
                if case in TRACE_CASES:
                    position_rms = max(position_rms, rms_difference(traces["x_true_z [m]"], ref_traces["x_true_z [m]"]))
                    force_rms = max(force_rms, rms_difference(traces["F_en_true_z [N]"], ref_traces["F_en_true_z [N]"]))
            substeps = math.ceil(sample_s / step_s)
            print(f"| {step_s} ({substeps}) | " + " | ".join(cells)
                  + f" | {position_rms:.2f} | {force_rms:.4f} | {'yes' if same_verdicts else 'NO'} |")


if __name__ == "__main__":
    main(sys.argv[1:])
