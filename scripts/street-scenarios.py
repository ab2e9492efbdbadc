#!/usr/bin/env python3
"""Writes the scale scenarios on generated street networks (issue 28):
`scenarios/networks/street-N.json` by `dhn network generate --consumers N
--seed 1 --substation building --template scenarios/networks/paper-3.json`
and `scenarios/scale/street-N-{dmpc,cmpc}-10h.json`, the scarcity day of
SPEC §6.1 (T_amb = -5 °C, T_set = 18 °C, buildings at 15, 16, 17 °C
repeating in node order, pipes 50 °C, return 30 °C; the producer in
`demand` mode, starting at 50 °C).

    python3 scripts/street-scenarios.py [DHN] [N ...]   (default: 100 300)
"""
import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def tuning(kind, n):
    """CMPC retries a stalled solve from the t = 0 guess; ALADIN eliminates
    the consumers' mass balances in its coupled step (`eliminate_balances`,
    a fifth faster on streets), and on streets of 300 buildings and more
    takes proximal weights of 1e6 instead of the default 1e5, with which
    its rounds diverge there (docs/controllers.md)."""
    if kind == "cmpc":
        return {"tuning": {"second_start": True}}
    coordination = {"kind": "aladin", "eliminate_balances": True}
    if n >= 300:
        coordination.update({"proximal_temp": 1e6, "proximal_flow": 1e6})
    return {"tuning": {"coordination": coordination}}


def network(dhn, n, out):
    """Generates the street of n consumers into `out`; its buildings' names."""
    subprocess.run(
        [dhn, "network", "generate", "--consumers", str(n), "--seed", "1",
         "--substation", "building", "--template", str(REPO / "scenarios/networks/paper-3.json"),
         "--out", str(out)],
        check=True, cwd=REPO, capture_output=True)
    nodes = json.loads(Path(out).read_text())["nodes"]
    return [x["name"] for x in nodes
            if any(s["kind"] == "building" for s in x.get("substations", []))]


def scenario(kind, n, network_path, buildings, duration_s=36000):
    """The scarcity day on the street of n consumers at `network_path`."""
    return {
        "network": str(network_path),
        "duration_s": duration_s,
        "sample_time_s": 900,
        "initial": {
            "pipes_c": 50,
            "return_c": 30,
            "buildings_c": {b: 15 + i % 3 for i, b in enumerate(buildings)},
        },
        "producer": {"mode": "demand", "initial_supply_temp_c": 50,
                     "initial_flow_kg_s": 0},
        "ambient_c": {"kind": "constant", "value": -5},
        "setpoint_c": {"kind": "constant", "value": 18},
        "controller": {"kind": kind, **tuning(kind, n)},
        "output": {"plots": False},
    }


def main():
    args = sys.argv[1:]
    dhn = args.pop(0) if args and not args[0].isdigit() else str(REPO / "target/release/dhn")
    sizes = [int(a) for a in args] or [100, 300]
    for n in sizes:
        net = REPO / f"scenarios/networks/street-{n}.json"
        buildings = network(dhn, n, net)
        print(f"wrote {net.relative_to(REPO)}")
        for kind in ("dmpc", "cmpc"):
            s = scenario(kind, n, f"../networks/street-{n}.json", buildings)
            out = REPO / f"scenarios/scale/street-{n}-{kind}-10h.json"
            out.write_text(json.dumps(s, indent=2) + "\n")
            print(f"wrote {out.relative_to(REPO)}")


if __name__ == "__main__":
    main()
