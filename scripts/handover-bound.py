#!/usr/bin/env python3
"""The extended scheme's handover over the operator population against the latency bound.

Runs `handoff sweep` on Exp2 with presets/extended.json over 64 operators of the shipped
population (seed 1) at platform stiffness 1e4, 5e4 and 5e5 N/m, on the shipped gantry and on a
nearly friction-free Z (F_c = F_s = 0.5 N), and

- writes docs/figures/handover-bound.svg: each operator's force drop (truth and estimate)
  against D_lat, the drop the gantry's sensing-to-acting latency makes unavoidable
  (src/eval/release_bound.rs), with the 1 N target and the envelope max(1 N, D_lat);
- prints the Markdown table of docs/operators.md (binned by D_lat), and with --write puts it
  between the `handover-bound table` markers there;
- with --write also puts the per-stiffness tables of the population's first 16 operators (the
  same operators as `--samples 16`: operator i of a seed does not depend on N) between the
  `handover-16 table: GANTRY` markers of docs/operators.md.

Usage: scripts/handover-bound.py BINARY [--seed S] [--samples N] [--write]
"""

import argparse
import json
import re
import subprocess
from pathlib import Path

STIFFNESS = "1e4,5e4,5e5"
FREE_Z = ["--set", "plant.coulomb_friction_n.z=0.5", "--set", "plant.static_friction_n.z=0.5"]
BINS = [(0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 8.0)]
FIGURE = Path("docs/figures/handover-bound.svg")
PAGE = Path("docs/operators.md")
MARKERS = re.compile(r"(<!-- handover-bound table: .*? -->\n)(.*?)(<!-- end handover-bound table -->)", re.DOTALL)


def sweep(binary, seed, samples, gantry):
    command = [binary, "sweep", "--scenario", "exp2", "--preset", "presets/extended.json",
               "--controller", "proposed", "--operators", "default", "--samples", str(samples),
               "--seed", str(seed), "--grid", f"plant.platform.stiffness_n_per_m={STIFFNESS}", "--json"]
    done = subprocess.run(command + gantry, capture_output=True, text=True)
    if done.returncode not in (0, 3):
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}): {done.stderr}")
    return json.loads(done.stdout)


def figures(row):
    t, e = row["metrics"], row["metrics_estimated"]
    return {"drop_t": t["force_drop_n"], "drop_e": e["force_drop_n"],
            "over_t": t["force_overshoot_n"], "over_e": e["force_overshoot_n"]}


def table(rows_by_gantry):
    lines = ["| gantry | D_lat [N] | runs | worst drop est. \\| true [N] | worst overshoot est. \\| true [N] "
             "| over 1 N | over max(1 N, D_lat) |", "|---|---|---|---|---|---|---|"]
    for gantry, rows in rows_by_gantry.items():
        for lo, hi in BINS:
            inside = [r for r in rows if lo <= r["unavoidable_release_drop_n"] < hi]
            if not inside:
                continue
            f = [figures(r) for r in inside]
            worst = lambda k: max(x[k] for x in f)
            over_target = sum(max(x.values()) > 1.0 for x in f)
            over_bound = sum(max(x.values()) > max(1.0, r["unavoidable_release_drop_n"]) for x, r in zip(f, inside))
            lines.append(f"| {gantry} | {lo:g} – {hi:g} | {len(inside)} | {worst('drop_e'):.2f} \\| {worst('drop_t'):.2f} "
                         f"| {worst('over_e'):.2f} \\| {worst('over_t'):.2f} | {over_target} | {over_bound} |")
    return "\n".join(lines) + "\n"


SIXTEEN = re.compile(r"(<!-- handover-16 table: (.*?) -->\n)(.*?)(<!-- end handover-16 table -->)", re.DOTALL)


def nearest_rank(values, q):
    """The nearest-rank q-quantile of (value, operator) pairs, as the CLI's population rows."""
    ordered = sorted(values, key=lambda v: v[0])
    return ordered[max(0, min(len(ordered) - 1, -(-int(q * len(ordered) * 1000) // 1000) - 1))]


def stiffness_table(rows, operators=16):
    """p50 / p95 / worst of drop and overshoot per platform stiffness over the first operators."""
    lines = ["| platform stiffness [N/m] | drop est. p50 / p95 / worst (#) | drop true p50 / p95 / worst (#) "
             "| overshoot est. p50 / p95 / worst (#) | overshoot true p50 / p95 / worst (#) "
             "| operators over 1 N (any of the four) | of them with D_lat > 1 N | not stable |",
             "|---|---|---|---|---|---|---|---|"]
    for stiffness in STIFFNESS.split(","):
        inside = [r for r in rows if r["operator"]["index"] < operators and dict(r["point"])["plant.platform.stiffness_n_per_m"] == stiffness]
        cells = []
        for key in ("drop_e", "drop_t", "over_e", "over_t"):
            values = [(figures(r)[key] or 0.0, r["operator"]["index"]) for r in inside]
            p50, p95 = nearest_rank(values, 0.5)[0], nearest_rank(values, 0.95)[0]
            worst = max(values, key=lambda v: v[0])
            cells.append(f"{p50:.2f} / {p95:.2f} / {worst[0]:.2f} (#{worst[1]})")
        over = sorted(r["operator"]["index"] for r in inside if max((v or 0.0) for v in figures(r).values()) > 1.0)
        with_bound = sum(1 for r in inside if r["operator"]["index"] in over and r["unavoidable_release_drop_n"] > 1.0)
        unstable = sum(1 for r in inside if not r["stable"])
        lines.append(f"| {stiffness} | {' | '.join(cells)} | {len(over)} of {len(inside)}: {over} | {with_bound} | {unstable} |")
    return "\n".join(lines) + "\n"


def svg(rows_by_gantry, title):
    width, height, margin = 640, 440, 60
    top = 8.0  # N, both axes
    x = lambda v: margin + (width - 2 * margin) * min(v, top) / top
    y = lambda v: height - margin - (height - 2 * margin) * min(v, top) / top
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" font-size="12">',
           f'<rect width="{width}" height="{height}" fill="white"/>']
    for tick in range(0, int(top) + 1):
        out.append(f'<line x1="{x(tick)}" y1="{y(0)}" x2="{x(tick)}" y2="{y(top)}" stroke="#eee"/>')
        out.append(f'<line x1="{x(0)}" y1="{y(tick)}" x2="{x(top)}" y2="{y(tick)}" stroke="#eee"/>')
        out.append(f'<text x="{x(tick)}" y="{y(0) + 16}" text-anchor="middle">{tick}</text>')
        out.append(f'<text x="{x(0) - 8}" y="{y(tick) + 4}" text-anchor="end">{tick}</text>')
    out.append(f'<polyline points="{x(0)},{y(1)} {x(1)},{y(1)} {x(top)},{y(top)}" fill="none" stroke="black" stroke-width="1.5"/>')
    out.append(f'<text x="{x(6.2)}" y="{y(6.6)}" text-anchor="end">envelope max(1 N, D_lat)</text>')
    out.append(f'<line x1="{x(0)}" y1="{y(1)}" x2="{x(top)}" y2="{y(1)}" stroke="black" stroke-dasharray="4 3"/>')
    out.append(f'<text x="{x(top) - 4}" y="{y(1) - 4}" text-anchor="end">1 N target</text>')
    colours = {"as shipped": "#1f77b4", "friction-free Z": "#d62728"}
    for gantry, rows in rows_by_gantry.items():
        c = colours[gantry]
        for r in rows:
            d, f = r["unavoidable_release_drop_n"], figures(r)
            out.append(f'<circle cx="{x(d):.1f}" cy="{y(f["drop_t"]):.1f}" r="3" fill="{c}" fill-opacity="0.7"/>')
            out.append(f'<circle cx="{x(d):.1f}" cy="{y(f["drop_e"]):.1f}" r="3" fill="none" stroke="{c}"/>')
    legend = [("as shipped, true drop", "#1f77b4", True), ("as shipped, estimated drop", "#1f77b4", False),
              ("friction-free Z, true drop", "#d62728", True), ("friction-free Z, estimated drop", "#d62728", False)]
    for i, (label, c, filled) in enumerate(legend):
        cy = margin + 6 + 16 * i
        fill = f'fill="{c}"' if filled else f'fill="none" stroke="{c}"'
        out.append(f'<circle cx="{margin + 12}" cy="{cy}" r="4" {fill}/><text x="{margin + 22}" y="{cy + 4}">{label}</text>')
    out.append(f'<text x="{width / 2}" y="{height - 18}" text-anchor="middle">D_lat: hand force let go within one latency τ = 4.8 ms [N] (truth)</text>')
    out.append(f'<text x="16" y="{height / 2}" transform="rotate(-90 16 {height / 2})" text-anchor="middle">force drop after the switch [N]</text>')
    out.append(f'<text x="{width / 2}" y="22" text-anchor="middle" font-size="14">{title}</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("binary")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    rows = {"as shipped": sweep(args.binary, args.seed, args.samples, []),
            "friction-free Z": sweep(args.binary, args.seed, args.samples, FREE_Z)}
    text = table(rows)
    print(text, end="")
    if args.write:
        FIGURE.parent.mkdir(parents=True, exist_ok=True)
        FIGURE.write_text(svg(rows, f"Exp2, extended preset, {args.samples} operators (seed {args.seed}), platform 1e4–5e5 N/m"))
        page = PAGE.read_text()
        if not MARKERS.search(page):
            raise SystemExit(f"{PAGE} has no handover-bound table markers")
        page = MARKERS.sub(lambda m: m.group(1) + text + m.group(3), page)
        page = SIXTEEN.sub(lambda m: m.group(1) + stiffness_table(rows[m.group(2)]) + m.group(4), page)
        PAGE.write_text(page)


if __name__ == "__main__":
    main()
