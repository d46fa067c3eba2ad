#!/usr/bin/env python3
"""The paper's scenarios, each metric held to its band (tests/hil_results/README.md).

For every config/examples/paper-*.yaml (and swarm-*.yaml) this checks the config (--check-config), flies each
variant its bands file (paper-*.bands.json, next to it) names with --runs 2 --seed 1 on the
mock radio and the simulated clock, and fails when a value leaves its band, printing the
band's reason. Python 3 standard library only.

    FLOCKD_EXE=build/daemon/flockd python3 tests/hil_results/test_paper_bands.py
    ... --only paper-dynamic,paper-linear       # some scenarios only (also FLOCKD_RESULTS_ONLY)
    ... --runs 2 --seed 1                       # the defaults
"""

import argparse
import csv
import glob
import json
import math
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EXAMPLES = os.path.join(ROOT, "config", "examples")


def variant_sets(name):
    """'full_state@0.5' -> setpoint full_state, max_speed 0.5; 'position' -> position."""
    kind, _, speed = name.partition("@")
    if kind not in ("full_state", "position"):
        raise ValueError(f"variant {name!r}: the setpoint kind must be full_state or position")
    sets = [f"stream.setpoint={kind}"]
    if speed:
        float(speed)
        sets.append(f"trajectory.max_speed={speed}")
    return sets


def designed_distances(recording):
    """Pair distances of the members' references in the middle of the trajectory."""
    ticks, cur = [], None
    with open(recording, newline="") as f:
        for r in csv.DictReader(f):
            if r["who"] == "vc":
                cur = (r["state"], {})
                ticks.append(cur)
            elif cur is not None:
                cur[1][r["who"]] = (float(r["x"]), float(r["y"]), float(r["z"]), r["role"])
    flying = [k for k, (st, _) in enumerate(ticks) if st == "flying"]
    if not flying:
        return {}
    drones = ticks[flying[len(flying) // 2]][1]
    mem = [n for n, v in drones.items() if v[3] == "member"]
    out = {}
    for i, a in enumerate(mem):
        for b in mem[i + 1:]:
            out[(a, b)] = out[(b, a)] = math.dist(drones[a][:3], drones[b][:3])
    return out


def select(report, path, design):
    """The values a metric path picks from an aggregate report: [(label, value)]."""
    runs = max(1, report.get("runs", 1))
    m = report["metrics"]
    parts = path.split(".")
    if path == "completed":
        return [(path, report.get("completed", 0) / runs)]
    if path == "min_separation":
        ms = m.get("min_separation")
        return [(path, ms["distance"] if ms else math.inf)]
    if path == "max_reference_error":
        return [(path, m.get("max_reference_error"))]
    if path == "separation_error":
        worst = []
        for d in m["drones"]:
            for other, s in d["separation"].items():
                if s and (d["name"], other) in design:
                    want = design[(d["name"], other)]
                    worst.append((f"separation_error {d['name']}-{other} ({s['mean']:.4f} m, designed "
                                  f"{want:.4f} m)", abs(s["mean"] - want) / want))
        if not worst:
            return [(path, None)]
        return [max(worst, key=lambda x: x[1])]
    if parts[0] == "reshapes":
        rs = report.get("reshapes", [])
        if parts[1:] == ["count"]:
            return [("reshapes.count (per run)", len(rs) / runs)]
        if len(parts) == 3 and parts[1] == "*":
            return [(f"reshapes[{i}].{parts[2]}", r.get(parts[2])) for i, r in enumerate(rs)] or [(path, None)]
    if parts[0] == "uploads" and len(parts) == 2:
        # Each onboard upload of every run (its onboard_ready event).
        out = []
        for k, run in enumerate(report.get("per_run", [report])):
            for e in run.get("events", []):
                if e.get("kind") == "onboard_ready":
                    out.append((f"run {k} {e['drone']} t={e['t']:.2f} {parts[1]}", e.get(parts[1])))
        return out or [(path, None)]
    if parts[0] == "drones":
        drones = {d["name"]: d for d in m["drones"]}
        names = list(drones) if parts[1] == "*" else [parts[1]]
        out = []
        for n in names:
            d = drones.get(n)
            if d is None:
                out.append((f"drones.{n}", None))
                continue
            if len(parts) == 4 and parts[2] in ("cohesion", "reference_error", "alignment"):
                s = d.get(parts[2])
                out.append((f"drones.{n}.{parts[2]}.{parts[3]}", s.get(parts[3]) if s else None))
            elif len(parts) == 5 and parts[2] == "separation":
                others = list(d["separation"]) if parts[3] == "*" else [parts[3]]
                for o in others:
                    s = d["separation"].get(o)
                    out.append((f"drones.{n}.separation.{o}.{parts[4]}", s.get(parts[4]) if s else None))
            else:
                raise ValueError(f"unknown metric path {path!r}")
        return out
    raise ValueError(f"unknown metric path {path!r}")


def check_bands(report, bands, design):
    failures, checked = [], 0
    for b in bands:
        lo, hi = b.get("min", -math.inf), b.get("max", math.inf)
        for label, v in select(report, b["metric"], design):
            checked += 1
            if v is None or not (lo <= v <= hi):
                shown = "missing" if v is None else f"{v:.4f}"
                failures.append(f"{label} = {shown}, band [{lo}, {hi}]: {b['reason']}")
    return failures, checked


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--flockd", default=os.environ.get("FLOCKD_EXE"))
    ap.add_argument("--only", default=os.environ.get("FLOCKD_RESULTS_ONLY", ""),
                    help="comma-separated scenario names (paper-linear, ...); default: all")
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    if not args.flockd:
        sys.exit("test_paper_bands: set FLOCKD_EXE or --flockd")
    only = {s.strip() for s in args.only.split(",") if s.strip()}

    # The paper's scenarios, and the swarms at scale (issue 13's swarm-50).
    configs = sorted(glob.glob(os.path.join(EXAMPLES, "paper-*.yaml")) +
                     glob.glob(os.path.join(EXAMPLES, "swarm-*.yaml")))
    bands_files = sorted(glob.glob(os.path.join(EXAMPLES, "paper-*.bands.json")) +
                         glob.glob(os.path.join(EXAMPLES, "swarm-*.bands.json")))
    problems = []
    have = {os.path.basename(p)[: -len(".bands.json")] for p in bands_files}
    for c in configs:
        name = os.path.basename(c)[: -len(".yaml")]
        if name not in have:
            problems.append(f"{name}.yaml has no bands file {name}.bands.json next to it")
    t0 = time.monotonic()
    total_checked = 0
    with tempfile.TemporaryDirectory(prefix="flockd-hil-results-") as tmp:
        for bf in bands_files:
            name = os.path.basename(bf)[: -len(".bands.json")]
            if only and name not in only:
                continue
            with open(bf) as f:
                spec = json.load(f)
            config = os.path.join(EXAMPLES, spec["scenario"])
            r = subprocess.run([args.flockd, "--config", config, "--check-config"],
                               capture_output=True, text=True)
            if r.returncode != 0:
                problems.append(f"{name}: --check-config failed ({r.returncode}): {r.stdout}{r.stderr}")
                continue
            for variant, bands in spec["variants"].items():
                stem = os.path.join(tmp, f"{name}-{variant}")
                cmd = [args.flockd, "--config", config, "--runs", str(args.runs), "--seed", str(args.seed),
                       "--exit-when-done", "-q", "--report", stem + ".json",
                       "--set", f"recording.path={stem}.csv"]
                for s in variant_sets(variant):
                    cmd += ["--set", s]
                t1 = time.monotonic()
                r = subprocess.run(cmd, capture_output=True, text=True)
                dt = time.monotonic() - t1
                if not os.path.exists(stem + ".json"):
                    problems.append(f"{name} {variant}: no report (exit {r.returncode}):\n{r.stderr[-2000:]}")
                    continue
                with open(stem + ".json") as f:
                    report = json.load(f)
                rec = stem + ".csv.run0" if args.runs > 1 else stem + ".csv"
                design = designed_distances(rec) if os.path.exists(rec) else {}
                fails, n = check_bands(report, spec.get("all", []) + bands, design)
                total_checked += n
                status = "ok" if not fails else "FAILED"
                print(f"{name} {variant}: {n} values in their bands, {len(fails)} out ({dt:.2f} s) {status}",
                      flush=True)
                problems += [f"{name} {variant}: {x}" for x in fails]
                for p in glob.glob(stem + ".csv*"):
                    os.remove(p)
    print(f"test_paper_bands: {total_checked} values checked in {time.monotonic() - t0:.1f} s")
    if problems:
        print(f"\n{len(problems)} problem(s):")
        for p in problems:
            print("  " + p)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
