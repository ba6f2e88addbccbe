#!/usr/bin/env python3
"""Print the docs/results.md section of one or more `headcraft bench table1` runs.

    python3 scripts/table1_report.py OUT [OUT ...] [--command "..."] [--machine "..."]

The first run gives the Table 1 section (its tables, intervals and goal, wall time and
peak memory when `OUT/time.txt` holds GNU time's `-v` output); every run gives one row of
the settings table (what was tried and what it gave), so a sweep is recorded as measured.
"""

import argparse
import datetime
import json
import pathlib
import re


def load(out):
    summary = json.loads((out / "summary.json").read_text())
    peak = None
    time_file = out / "time.txt"
    if time_file.is_file():
        m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", time_file.read_text())
        if m:
            peak = int(m.group(1)) / 1024
    return summary, peak


def interval(row, metric, fmt):
    i = row["intervals"][metric]
    return f"{fmt.format(row[metric])} [{fmt.format(i['lo'])}, {fmt.format(i['hi'])}]"


def table_md(table):
    lines = [
        f"**{table['source']} maps**: {table['training_maps']} training maps, "
        f"{table['reference_heads']} reference heads, {table['heads_per_method']} heads per "
        f"method × {table['seeds']} seed(s), {table['resamples']} resamples, "
        f"{100 * table['level']:.0f} % intervals.",
        "",
        "| Method | heads | MMD-CD ↓ | COV-CD % ↑ | 1-NNA-CD % | JSD ↓ |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in table["rows"]:
        lines.append(
            f"| {r['method']} | {r['heads']} | {interval(r, 'mmd', '{:.3e}')} | "
            f"{interval(r, 'cov', '{:.1f}')} | {interval(r, 'nna', '{:.1f}')} | "
            f"{interval(r, 'jsd', '{:.3f}')} |"
        )
    g, d = table.get("goal"), table.get("ours_vs_pca")
    if g and d:
        lines += [
            "",
            f"ours − PCA, paired: MMD [{d['mmd']['lo']:.2e}, {d['mmd']['hi']:.2e}], COV "
            f"[{d['cov']['lo']:.1f}, {d['cov']['hi']:.1f}] points; MMD ratio "
            f"{g['mmd_ratio']:.2f}, COV ratio {g['cov_ratio']:.2f} (the paper: 0.62, 2.33). "
            f"Goal {'met' if g['mmd_below'] and g['cov_above'] else 'not met'}.",
        ]
    return "\n".join(lines)


def settings_row(summary, peak):
    o = summary["options"]
    g = o["gan"]
    reg = next(t for t in summary["tables"] if t["source"] == "registered")
    goal = reg.get("goal") or {}
    return (
        f"| {o['train_subjects']} / {o['reference_subjects']} | {o['gan_resolution']}² | "
        f"{g['latent']}, {g['mapping_layers']}, {g['channel_base']}/{g['channel_max']} | "
        f"{g['batch']} | {g['lr_g']:g}/{g['lr_d']:g} | {g['r1_gamma']:g} | "
        f"{'yes' if g['mirror'] else 'no'} | {g['kimg']:g} | "
        f"{goal.get('mmd_ratio', float('nan')):.2f} | {goal.get('cov_ratio', float('nan')):.2f} | "
        f"{summary['seconds'] / 60:.0f} min | "
        f"{'—' if peak is None else f'{peak:.0f} MB'} |"
    )


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=pathlib.Path)
    p.add_argument("--command", default="headcraft bench table1")
    p.add_argument("--machine", default="2-core machine")
    a = p.parse_args()
    runs = [load(r) for r in a.runs]
    summary, peak = runs[0]
    day = datetime.date.today().isoformat()
    print(f"`{a.command}` · {a.machine}, {summary['device']} · {day}\n")
    for t in summary["tables"]:
        print(table_md(t) + "\n")
    stages = ", ".join(f"{n} {s / 60:.1f} min" for n, s in summary["stage_seconds"])
    mem = "" if peak is None else f", peak resident memory {peak:.0f} MB"
    print(f"Wall time {summary['seconds'] / 60:.1f} min ({stages}){mem}.\n")
    print(
        "| train / reference | samples | latent, mapping, channels | batch | lr G/D | R1 γ "
        "| mirror | kimg | MMD ours/PCA | COV ours/PCA | wall | peak RSS |"
    )
    print("| --- | ---: | --- | ---: | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: |")
    for s, pk in runs:
        print(settings_row(s, pk))


if __name__ == "__main__":
    main()
