#!/usr/bin/env python3
"""What the switch of the shipped plant moved in Table I: every Table I figure (first transition,
estimate and truth) with the former plant (semi-implicit Euler, 20 sub-steps a sample), the
shipped one (velocity Verlet, 6) and a converged reference (semi-implicit Euler, 160), and which
of the two is nearer the reference. Only the figures that moved (at Table I's two decimals).

Usage: scripts/table1-plant-change.py [BINARY]   (default target/release/handoff; ~1 min)
"""
import json
import os
import subprocess
import sys

BINARY = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "target", "release", "handoff")
PLANTS = {
    "former": ["--set", "plant.integrator=semi_implicit_euler", "--set", "plant.substep_s=1e-4"],
    "shipped": [],
    "reference": ["--set", "plant.integrator=semi_implicit_euler", "--set", "plant.substep_s=1.25e-5"],
}
METRICS = [
    ("position_overshoot_mm", "pos. overshoot [mm]"),
    ("force_drop_n", "force drop [N]"),
    ("force_overshoot_n", "force overshoot [N]"),
    ("settling_time_s", "settling [s]"),
    ("steady_state_error_pct", "ss error [%]"),
]
RUNS = [("proposed", "proposed"), ("extended", "proposed (`extended`)"), ("baseline", None),
        ("proposed_paper_timing", "proposed (paper timing)"), ("baseline_paper_timing", None)]


def table(plant_args):
    out = subprocess.run([BINARY, "table1", "--json", *plant_args], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def figures(rows):
    """{(experiment, run label, metric label, measure): value} of every first transition."""
    found = {}
    for row in rows:
        for key, label in RUNS:
            run = row.get(key)
            if not run:
                continue
            name = label or (run["controller"] + (" (paper timing)" if "paper_timing" in key else ""))
            for source, measure in (("transitions_estimated", "est."), ("transitions", "true")):
                if not run[source]:
                    continue
                first = run[source][0]
                for metric, metric_label in METRICS:
                    found[(row["experiment"], name, metric_label, measure)] = first[metric]
    return found


def main():
    tables = {plant: figures(table(args)) for plant, args in PLANTS.items()}
    print("| exp | controller | figure | former: Euler, 20 | shipped: Verlet, 6 | reference: Euler, 160 | nearer the reference |")
    print("|---|---|---|---|---|---|---|")
    moved = nearer = 0
    for key, former in tables["former"].items():
        shipped, reference = tables["shipped"][key], tables["reference"][key]
        show = lambda v: "–" if v is None else f"{v:.2f}"
        if show(former) == show(shipped):
            continue
        moved += 1
        if None in (former, shipped, reference):
            verdict = "–"
        else:
            gap_former, gap_shipped = abs(former - reference), abs(shipped - reference)
            verdict = "shipped" if gap_shipped < gap_former else ("former" if gap_former < gap_shipped else "tie")
            nearer += verdict == "shipped"
        experiment, controller, figure, measure = key
        print(f"| {experiment} | {controller} | {figure} {measure} | {show(former)} | {show(shipped)} | {show(reference)} | {verdict} |")
    print(f"\n{moved} of {len(tables['former'])} figures moved; the shipped plant is nearer the reference in {nearer}.")


main()
