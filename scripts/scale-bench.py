#!/usr/bin/env python3
"""DMPC and CMPC at scale (issue 28, SPEC 6): per-step controller time of
generated lines and trees of hundreds to thousands of buildings, with the
rounds, the Newton systems of ALADIN's coupled steps and the peak memory.

Not a test: it prints a Markdown table. Each network is generated from the
paper's building (`dhn network line` / `tree`) and run under the scenario
of `scenarios/scale/line-100.json` scaled to it: the producer's initial
flow its limit (5 kg/s a building), the flow rate limit scaled alike, all
buildings starting at 16 C, the ambient at -5 C. Step 0 (the cold start)
is reported apart from the median and maximum of the others.

The generated streets (`dhn network generate --consumers N --seed 1`)
run under `scripts/street-scenarios.py`'s scarcity day instead, as
`scenarios/scale/street-N-*-10h.json` do.

    scripts/scale-bench.py [--steps 8] [--only line-1000] [--controller dmpc|cmpc] [--threads 2]

Networks: line-200, line-1000, tree-341 (depth 5, branching 4),
tree-1023 (depth 10, branching 2) and the streets street-100, street-300
and street-1000.
"""

import argparse
import csv
import importlib.util
import json
import re
import statistics
import subprocess
import tempfile
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DHN = ROOT / "target" / "release" / "dhn"
TEMPLATE = ROOT / "scenarios" / "networks" / "paper-3.json"
BASE = ROOT / "scenarios" / "scale" / "line-100.json"
NETWORKS = {
    "line-200": ["line", "--buildings", "200"],
    "line-1000": ["line", "--buildings", "1000"],
    "tree-341": ["tree", "--depth", "5", "--branching", "4"],
    "tree-1023": ["tree", "--depth", "10", "--branching", "2"],
}
STREETS = {"street-100": 100, "street-300": 300, "street-1000": 1000}
PEAK = re.compile(r"Maximum resident set size \(kbytes\): (\d+)")


def street_scenarios():
    """scripts/street-scenarios.py as a module (its name is not an identifier)."""
    spec = importlib.util.spec_from_file_location("streets", ROOT / "scripts" / "street-scenarios.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def scenario(folder, name, steps, controller):
    """The network generated into `folder` and its scenario: (path, buildings)."""
    network = Path(folder) / f"{name}.json"
    path = Path(folder) / f"{name}-{controller}.json"
    if name in STREETS:
        streets = street_scenarios()
        names = streets.network(str(DHN), STREETS[name], network)
        s = streets.scenario(controller, STREETS[name], network, names, steps * 900)
        path.write_text(json.dumps(s))
        return path, len(names)
    subprocess.run(
        [str(DHN), "network", *NETWORKS[name], "--template", str(TEMPLATE), "--out", str(network)],
        check=True,
        capture_output=True,
    )
    buildings = len(json.loads(network.read_text())["buildings"])
    s = json.loads(BASE.read_text())
    base_buildings = 100
    s["network"] = str(network)
    s["duration_s"] = steps * s["sample_time_s"]
    s["initial"]["buildings_c"] = 16
    s["producer"]["initial_flow_kg_s"] = 5.0 * buildings
    tuning = s["controller"].setdefault("tuning", {})
    limits = tuning.setdefault("rate_limits", {})
    limits["flow_kg_s"] = limits.get("flow_kg_s", 66.66666666666667) * buildings / base_buildings
    s["controller"]["kind"] = controller
    s["output"] = {"plots": False}
    path.write_text(json.dumps(s))
    return path, buildings


def run(path, out, threads):
    """Runs `path` under /usr/bin/time; the peak memory in MB."""
    done = subprocess.run(
        ["/usr/bin/time", "-v", str(DHN), "run", str(path), "--out", str(out), "--quiet",
         "--threads", str(threads)],
        check=True,
        capture_output=True,
        text=True,
    )
    return int(PEAK.search(done.stderr).group(1)) / 1024


def figures(out):
    """Per step: controller seconds; and rounds and Newton systems per step."""
    with open(out / "timings.csv") as f:
        seconds = [float(r["controller_s"]) for r in csv.DictReader(f)]
    rounds, systems = defaultdict(int), defaultdict(int)
    coordination = out / "coordination.csv"
    if coordination.exists():
        with open(coordination) as f:
            for r in csv.DictReader(f):
                rounds[r["time"]] += 1
                systems[r["time"]] += int(float(r.get("sweeps") or 0))
    return seconds, list(rounds.values()), list(systems.values())


def span(values):
    return f"{min(values)}–{max(values)}" if values else "–"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--only", choices=sorted([*NETWORKS, *STREETS]))
    parser.add_argument("--controller", choices=["dmpc", "cmpc"], default="dmpc")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    names = [args.only] if args.only else [*NETWORKS, *STREETS]
    print(f"| network | buildings | {args.controller} step 0 s | median s | max s (steps ≥ 1) "
          "| rounds / step | Newton systems / step | peak MB |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for name in names:
            path, buildings = scenario(folder, name, args.steps, args.controller)
            out = Path(folder) / f"out-{name}"
            peak = run(path, out, args.threads)
            seconds, rounds, systems = figures(out)
            later = seconds[1:] or seconds
            print(f"| {name} | {buildings} | {seconds[0]:.2f} | {statistics.median(later):.2f} "
                  f"| {max(later):.2f} | {span(rounds)} | {span(systems)} | {peak:.0f} |",
                  flush=True)


if __name__ == "__main__":
    main()
