#!/usr/bin/env python3
"""Print the benchmark tables of docs/benchmarks.md from measured results.

Reads criterion's medians (`target/criterion/**/new/estimates.json`, written by
`cargo bench`) and, when given, the results folder of the PyTorch / SciPy reference
benchmarks (one JSON line per `<name>.json`, as their `run_all.sh` writes them). Prints
Markdown: a "command, machine, date" line, then the kernels that have a reference beside
its time and the ratio, then every other kernel.

Usage:
    python3 scripts/bench_table.py [--criterion target/criterion] [--peer RESULTS_DIR]

Only the standard library is used.
"""

import argparse
import datetime
import json
import os
import platform
import sys

# Our criterion id -> (peer result file, how to find its timing record, what is compared).
PAIRS = [
    ("losses/chamfer_100k", "chamfer_fast",
     lambda r: _chamfer(r, 100_000, "ckdtree_plus_torch_grad"),
     "Chamfer 100K × 100K, forward + backward", "cKDTree indices + PyTorch gradient"),
    ("registration/register_stage1_step", "registration_kd",
     lambda r: _registration(r, 81_002),
     "one stage-1 registration iteration, ~80K vertices, 100K scan points",
     "cKDTree + PyTorch, 81,002 vertices"),
    ("stylegan2/sg2_g_step", "stylegan2", lambda r: r["results"]["G_step"],
     "StyleGAN2 G step (64², batch 8)", "PyTorch"),
    ("stylegan2/sg2_d_step", "stylegan2", lambda r: r["results"]["D_step_noR1"],
     "StyleGAN2 D step", "PyTorch"),
    ("stylegan2/sg2_d_step_r1", "stylegan2", lambda r: r["results"]["D_step_R1"],
     "StyleGAN2 D step with exact R1", "PyTorch (double backward)"),
    ("invert/invert_step", "inversion", lambda r: r["per_step"],
     "one W+ inversion step (30 % mask)", "PyTorch"),
]


def _chamfer(r, n, variant):
    for rec in r["results"]:
        if rec.get("n") == n and rec.get("variant") == variant and "skipped" not in rec:
            return rec
    return None


def _registration(r, vertices):
    records = r["results"] if "results" in r else [r]
    for rec in records:
        if rec.get("template_vertices") == vertices and rec.get("variant") == "ckdtree":
            return rec.get("iter")
    return None


def peer_median_ms(stats):
    """The median over the runs no other process disturbed (< 5 % of the CPUs), as the
    reference scripts report it; the median of all runs when none was flagged."""
    if stats is None:
        return None
    if stats.get("clean_runs", stats["runs"]) == stats["runs"]:
        return stats.get("clean_median_ms", stats["median_ms"])
    return stats.get("clean_median_ms")


def read_criterion(root):
    """{id: (median in ms, modification time)} for every `new/estimates.json` under root."""
    out = {}
    for dirpath, _dirs, files in os.walk(root):
        if os.path.basename(dirpath) != "new" or "estimates.json" not in files:
            continue
        bench_dir = os.path.dirname(dirpath)
        bench_id = os.path.relpath(bench_dir, root).replace(os.sep, "/")
        meta = os.path.join(dirpath, "benchmark.json")
        if os.path.exists(meta):
            with open(meta) as f:
                bench_id = json.load(f).get("full_id", bench_id)
        path = os.path.join(dirpath, "estimates.json")
        with open(path) as f:
            est = json.load(f)
        out[bench_id] = (est["median"]["point_estimate"] / 1e6, os.path.getmtime(path))
    return out


def read_peer(folder, name):
    path = os.path.join(folder, name + ".json")
    if not os.path.exists(path) or os.path.getsize(path) == 0:
        return None, None
    with open(path) as f:
        lines = f.read().strip().splitlines()
    return json.loads(lines[-1]), os.path.getmtime(path)


def fmt_ms(ms):
    if ms is None:
        return "—"
    if ms >= 100:
        return f"{ms:,.0f} ms"
    if ms >= 1:
        return f"{ms:.1f} ms"
    return f"{ms * 1e3:.1f} µs"


def machine_line(peer_env):
    cpu = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    words = [f"{os.cpu_count()} cores", cpu or platform.processor() or platform.machine()]
    if peer_env:
        words.append(f"PyTorch {peer_env.get('torch', '?')}, SciPy {peer_env.get('scipy', '?')}")
    return ", ".join(w for w in words if w)


def day(ts):
    return datetime.datetime.fromtimestamp(ts, datetime.timezone.utc).strftime("%Y-%m-%d")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--criterion", default=os.path.join("target", "criterion"),
                    help="criterion's output folder (default: target/criterion)")
    ap.add_argument("--peer", help="results folder of the reference benchmarks")
    args = ap.parse_args()

    ours = read_criterion(args.criterion)
    if not ours:
        sys.exit(f"{args.criterion}: no criterion results (new/estimates.json); run cargo bench first")

    rows, used, stamps, env = [], set(), [t for _, t in ours.values()], None
    for our_id, peer_name, pick, what, peer_what in PAIRS:
        if our_id not in ours:
            continue
        peer_ms = None
        if args.peer:
            record, ts = read_peer(args.peer, peer_name)
            if record is not None:
                env = env or record.get("env")
                peer_ms = peer_median_ms(pick(record))
                stamps.append(ts)
        ms = ours[our_id][0]
        ratio = f"**{ms / peer_ms:.2f}×**" if peer_ms else "—"
        rows.append(f"| {what} | `{our_id}` | {fmt_ms(ms)} | {fmt_ms(peer_ms)} ({peer_what}) | {ratio} |")
        used.add(our_id)

    dates = sorted({day(t) for t in stamps})
    span = dates[0] if len(dates) == 1 else f"{dates[0]} – {dates[-1]}"
    command = "cargo bench" + (f" + reference scripts ({args.peer})" if args.peer else "")
    print(f"`{command}`, medians · {machine_line(env)} · {span}")
    print()
    if rows:
        print("| what | bench id | ours | reference | ours ÷ reference |")
        print("| --- | --- | ---: | ---: | ---: |")
        print("\n".join(rows))
        print()
    rest = sorted(k for k in ours if k not in used)
    if rest:
        print("| bench id | median |")
        print("| --- | ---: |")
        for k in rest:
            print(f"| `{k}` | {fmt_ms(ours[k][0])} |")


if __name__ == "__main__":
    main()
