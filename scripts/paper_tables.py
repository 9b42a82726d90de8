#!/usr/bin/env python3
"""Reproduces the structure of the LodeStar paper's Tables III-V (and the k table) on simulated voyages.

Generates the scenario set with `lodestar simulate`, runs every configuration of the paper's tables with
`lodestar run`, and writes a Markdown table of translation / rotation APE (after planar SE(2) alignment) per
scenario, plus the trajectory plots of every run.

    python3 scripts/paper_tables.py                 # all scenarios, default lengths -> out/paper-tables/
    python3 scripts/paper_tables.py --frames 120    # shorter voyages (quick check)
    python3 scripts/paper_tables.py --frames 100 --tables III   # the README's table only
"""
import argparse
import datetime
import json
import os
import platform
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# Rows: (table, label, run flags). "Overlap" = overlap elimination, "LodeStar" = descriptor rotation prior.
CONFIGS = [
    ("III", "CFEAR (k-strongest)", dict(features="kstrongest", overlap="off", lodestar="off")),
    ("III", "Contour", dict(features="contour", overlap="off", lodestar="off")),
    ("III", "k-nearest", dict(features="knearest", overlap="off", lodestar="off")),
    ("III", "Proposed (contour + k-nearest + overlap + LodeStar)",
     dict(features="contour+knearest", overlap="on", lodestar="on")),
    ("IV", "Contour + Overlap", dict(features="contour", overlap="on", lodestar="off")),
    ("IV", "Contour + k-nearest", dict(features="contour+knearest", overlap="off", lodestar="off")),
    ("IV", "Contour + LodeStar", dict(features="contour", overlap="off", lodestar="on")),
    ("IV", "Contour + Overlap + LodeStar", dict(features="contour", overlap="on", lodestar="on")),
    ("IV", "Contour + k-nearest + LodeStar", dict(features="contour+knearest", overlap="off", lodestar="on")),
    ("V", "k-nearest + Overlap", dict(features="knearest", overlap="on", lodestar="off")),
    ("V", "k-nearest + LodeStar", dict(features="knearest", overlap="off", lodestar="on")),
    ("V", "k-nearest + Overlap + LodeStar", dict(features="knearest", overlap="on", lodestar="on")),
]
K_VALUES = [10, 20, 50, 100]


def run(cmd, log):
    with open(log, "w") as out:
        result = subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT)
    return result.returncode


def slug(text):
    return "".join(c if c.isalnum() else "-" for c in text.lower()).strip("-").replace("--", "-")


def cell(summary):
    if summary is None:
        return "failed"
    ev = summary.get("evaluation")
    if not ev:
        return "n/a"
    t = ev["ape"]["translation_m"]["rmse"]
    r = ev["ape"]["rotation_deg"]["rmse"]
    path = ev.get("ground_truth_path_length_m") or 0.0
    share = f" ({100.0 * t / path:.2f} %)" if path > 0 else ""
    return f"{t:.2f}{share} / {r:.2f}"


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lodestar", default=os.path.join(ROOT, "build", "bin", "lodestar"))
    parser.add_argument("--out", default=os.path.join(ROOT, "out", "paper-tables"))
    parser.add_argument("--frames", type=int, default=0, help="frames per scenario (0 = scenario default)")
    parser.add_argument("--scenarios", nargs="*", default=None)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--threads", type=int, default=0)
    parser.add_argument("--no-k-table", action="store_true")
    parser.add_argument("--tables", nargs="*", default=None, choices=["III", "IV", "V", "k"],
                        help="only these tables (default: all); III is the one the README shows")
    parser.add_argument("--reuse", action="store_true", help="keep the runs whose summary.json exists")
    args = parser.parse_args()

    if not os.path.exists(args.lodestar):
        sys.exit(f"paper_tables: {args.lodestar} not found; build first (bash scripts/build.sh)")
    listing = subprocess.run([args.lodestar, "simulate", "--list"], capture_output=True, text=True, check=True)
    all_scenarios = [line.split()[0] for line in listing.stdout.splitlines() if line.strip()]
    # The paper's tables are about odometry: the test scenario and the loop-closure voyages (docs/loop-closure.md)
    # are left out unless named.
    not_odometry = {"spin-in-place", "circuit-laps", "ferry-there-and-back", "survey-lawnmower", "aliasing-marina"}
    scenarios = args.scenarios or [s for s in all_scenarios if s not in not_odometry]
    os.makedirs(args.out, exist_ok=True)

    # 1. The scenario set.
    for name in scenarios:
        seq = os.path.join(args.out, "sequences", name)
        if os.path.exists(os.path.join(seq, "radar", "timestamp.txt")) and args.frames == 0:
            continue
        cmd = [args.lodestar, "simulate", "--scenario", name, "--output", seq, "--seed", str(args.seed),
               "--overwrite", "--quiet"]
        if args.frames:
            cmd += ["--frames", str(args.frames)]
        print(f"simulate {name}", flush=True)
        if run(cmd, os.path.join(args.out, f"simulate-{name}.log")) != 0:
            sys.exit(f"paper_tables: simulating {name} failed, see {args.out}/simulate-{name}.log")

    # 2. Every configuration on every scenario.
    wanted = set(args.tables) if args.tables else {"III", "IV", "V", "k"}
    # Tables IV and V start from the Contour and k-nearest rows of Table III.
    baselines = ({"Contour"} if "IV" in wanted else set()) | ({"k-nearest"} if "V" in wanted else set())
    runs = [(table, label, flags) for table, label, flags in CONFIGS if table in wanted or label in baselines]
    if not args.no_k_table and "k" in wanted:
        for k in K_VALUES:
            runs.append(("k", f"Proposed, k={k}",
                         dict(features="contour+knearest", overlap="on", lodestar="on", k=str(k))))
    results = {}
    for table, label, flags in runs:
        for name in scenarios:
            out_dir = os.path.join(args.out, "runs", slug(label), name)
            cmd = [args.lodestar, "run", os.path.join(args.out, "sequences", name), "--output", out_dir, "--quiet",
                   "--threads", str(args.threads)]
            for key, value in flags.items():
                cmd += [f"--{key}", value]
            if args.reuse and os.path.exists(os.path.join(out_dir, "summary.json")):
                code = 0
            else:
                print(f"run {label} on {name}", flush=True)
                code = run(cmd, os.path.join(args.out, f"run-{slug(label)}-{name}.log"))
            summary = None
            if code == 0:
                with open(os.path.join(out_dir, "summary.json")) as f:
                    summary = json.load(f)
            results[(label, name)] = summary

    # 3. The Markdown tables.
    lines = [f"Measured {datetime.date.today().isoformat()} on {platform.node()} ({platform.machine()}, "
             f"{os.cpu_count()} cores) with `python3 scripts/paper_tables.py"
             + (f" --frames {args.frames}" if args.frames else "") + "`.",
             "Cells: translational APE RMSE in metres (and in % of the path) / rotational APE RMSE in degrees, "
             "after a planar SE(2) alignment (as evo_ape --align); 'failed' = the run exited with an error.", ""]
    paths = {}
    for name in scenarios:
        any_summary = next((results[(label, name)] for _, label, _ in runs if results.get((label, name))), None)
        if any_summary and any_summary.get("evaluation"):
            paths[name] = any_summary["evaluation"].get("ground_truth_path_length_m", 0.0)
    solvers = {r["effective_config"]["registration"]["solver"] for r in results.values()
               if r and "solver" in r.get("effective_config", {}).get("registration", {})}
    if solvers:
        lines.insert(2, f"Registration solver: {', '.join(sorted(solvers))}.")
    header = "| Configuration | " + " | ".join(f"`{n}` ({paths.get(n, 0):.0f} m)" for n in scenarios) + " |"
    rule = "|---|" + "---|" * len(scenarios)
    titles = {"III": "Table III: baselines and the proposed method",
              "IV": "Table IV: contour ablation", "V": "Table V: k-nearest ablation",
              "k": "Table VI: number of nearest points k (proposed method)"}
    for table in ["III", "IV", "V", "k"]:
        rows = [(label) for t, label, _ in runs if t == table and (t in wanted)]
        if table == "IV" and rows:
            rows = ["Contour"] + rows
        if table == "V" and rows:
            rows = ["k-nearest"] + rows
        if not rows:
            continue
        lines += [f"#### {titles[table]}", "", header, rule]
        for label in rows:
            lines.append(f"| {label} | " + " | ".join(cell(results.get((label, n))) for n in scenarios) + " |")
        lines.append("")
    text = "\n".join(lines)
    with open(os.path.join(args.out, "tables.md"), "w") as f:
        f.write(text + "\n")
    print(text)
    print(f"\nplots: {args.out}/runs/<configuration>/<scenario>/trajectory.png")


if __name__ == "__main__":
    main()
