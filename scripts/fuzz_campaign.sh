#!/usr/bin/env bash
# The fuzz campaign of docs/fuzzing.md: every target in fuzz/, one at a time, one libFuzzer
# process each, seeded from fuzz/seeds/<target>/ into fuzz/corpus/<target>/ (kept between
# runs). Prints the table rows of docs/fuzzing.md; logs go to fuzz/logs/<target>.log and
# crashing inputs to fuzz/artifacts/<target>/.
#
#   scripts/fuzz_campaign.sh                  every target
#   scripts/fuzz_campaign.sh obj ply          some
#   RUNS=100000 MAX_TIME=60 scripts/fuzz_campaign.sh   shorter
#
# Needs the nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`). Seeds come from
# `cargo run --example fuzz_seeds` (committed under fuzz/seeds/).
set -euo pipefail
cd "$(dirname "$0")/../fuzz"

RUNS=${RUNS:-1000000}
MAX_TIME=${MAX_TIME:-1800}
# The targets write each input to a scratch file: on tmpfs, as on ext4 rewriting a file
# flushes it to disk (auto_da_alloc) and caps a target at a few hundred executions/s.
if [ -d /dev/shm ]; then export TMPDIR=${TMPDIR:-/dev/shm}; fi
ALL=(obj ply npy npz png uv_map regions register_toml run_config normalization checkpoint resume layout)
TARGETS=("${@:-${ALL[@]}}")

# Input size bound per target: a few times the largest seed.
max_len() {
    case $1 in
        checkpoint) echo 100000 ;;
        npz | png | uv_map) echo 16384 ;;
        resume) echo 65536 ;;
        *) echo 8192 ;;
    esac
}

cargo +nightly fuzz build --sanitizer none >/dev/null
mkdir -p logs
echo "command: scripts/fuzz_campaign.sh ${*:-} (RUNS=$RUNS MAX_TIME=$MAX_TIME), machine: $(nproc) cores, $(uname -m) $(uname -s), date: $(date -u +%Y-%m-%d)"
echo "| target | executions | wall s | exec/s | corpus | crashes this run |"
echo "| --- | ---: | ---: | ---: | ---: | ---: |"
for t in "${TARGETS[@]}"; do
    mkdir -p "corpus/$t" "artifacts/$t" "logs/$t"
    before=$(find "artifacts/$t" -type f | wc -l)
    start=$(date +%s)
    execs=0
    : >"logs/$t.log"
    # Targets that build networks on burn's autodiff backend leak there (about 135 KB per
    # `resume`, burn's tracked-parameter graph; one load per process in the CLI): they run
    # in processes of `chunk` inputs each on the same corpus, so the leak never reaches
    # the RSS limit. The others run in one process.
    chunk=$RUNS
    if [ "$t" = resume ]; then chunk=5000; fi
    while [ "$execs" -lt "$RUNS" ]; do
        left=$((MAX_TIME - ($(date +%s) - start)))
        [ "$left" -gt 0 ] || break
        runs=$((RUNS - execs < chunk ? RUNS - execs : chunk))
        # -jobs=1 -workers=1: one fuzzing process (libFuzzer then writes its log to
        # fuzz-0.log in the working directory).
        (cd "logs/$t" && "../../target/x86_64-unknown-linux-gnu/release/$t" \
            "../../corpus/$t" "../../seeds/$t" \
            -artifact_prefix="../../artifacts/$t/" \
            -runs="$runs" -max_total_time="$left" -max_len="$(max_len "$t")" \
            -rss_limit_mb=2048 -timeout=10 -jobs=1 -workers=1 -print_final_stats=1 \
            >/dev/null 2>&1) || true
        log="logs/$t/fuzz-0.log"
        cat "$log" >>"logs/$t.log"
        n=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || true)
        if [ -z "$n" ]; then
            # No final stats (a hard abort): take the last progress line.
            n=$(grep -o '^#[0-9]*' "$log" | tail -1 | tr -d '#' || echo 0)
        fi
        execs=$((execs + n))
        # A crash or out-of-memory ends the target's run (its input is in artifacts/).
        if grep -q '^==[0-9]*== ERROR: libFuzzer' "$log"; then break; fi
    done
    wall=$(($(date +%s) - start))
    after=$(find "artifacts/$t" -type f | wc -l)
    corpus=$(find "corpus/$t" -type f | wc -l)
    rate=$((execs / (wall > 0 ? wall : 1)))
    echo "| $t | $execs | $wall | $rate | $corpus | $((after - before)) |"
done
