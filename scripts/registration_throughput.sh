#!/usr/bin/env bash
# Register one scan folder dataset at the paper's settings with each throughput option and
# print the table of docs/results.md ("Registration throughput at the paper's settings").
# Usage: scripts/registration_throughput.sh DATA OUT   (DATA as `headcraft synth` writes it;
# OUT must not exist). Runs one after the other; needs a release build
# (`cargo build --release`) and python3.
set -euo pipefail
data=${1:?usage: $0 DATA OUT}
out=${2:?usage: $0 DATA OUT}
if [ -e "$out" ]; then
    echo "$out already exists" >&2
    exit 1
fi
bin=${HEADCRAFT:-target/release/headcraft}
mkdir -p "$out"
rows=(
    "cold|--search cold"
    "defaults|"
    "c2f1|--coarse-to-fine 1"
    "c2f2|--coarse-to-fine 2"
)
for row in "${rows[@]}"; do
    name=${row%%|*}
    flags=${row#*|}
    # shellcheck disable=SC2086
    "$bin" register --data "$data" --out "$out/$name" --input-scale 1 \
        --regions "$data/regions.json" --layout "$data/template.obj" $flags >&2
done
python3 - "$out" "$data" "${rows[@]}" <<'PY'
import datetime, glob, json, os, platform, sys

out, data, rows = sys.argv[1], sys.argv[2], sys.argv[3:]
print(f"`scripts/registration_throughput.sh {data} {out}` · {os.cpu_count()}-core "
      f"{platform.machine()} machine, release build · {datetime.date.today()}")
print()
print("| options | stage 1 on | stage 1 ms/it | stage 2 ms/it | scan wall time | scans an hour "
      "| error after stage 1 | final error |")
print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
for row in rows:
    name, flags = row.split("|", 1)
    for path in sorted(glob.glob(f"{out}/{name}/*/*/result.json")):
        r = json.load(open(path))
        e = r["error_mm"]
        def two_way(stage):
            t = e[stage]["truth"]
            return f"{t['accuracy']['mean']:.3f} / {t['completeness']['mean']:.3f} mm"
        s1, s2 = r["stage1_run"], r["stage2_run"]
        label = f"`{flags}`" if flags else "the defaults"
        print(f"| {label} | {s1['vertices']:,} vertices | {s1['ms_per_iteration']:.0f} "
              f"| {s2['ms_per_iteration']:.0f} | {r['seconds']:.0f} s "
              f"| {3600 / r['seconds']:.1f} | {two_way('stage1')} | {two_way('stage2')} |")
PY
