#!/usr/bin/env bash
# Wake-up latency of rexy's fastest real-time task against cyclictest on this machine.
#
#   tools/latency.sh [PAIRS] [DIAGRAM]      (defaults: 3 pairs, diagrams/jog_robin2.toml)
#
# Alternates PAIRS runs of `cyclictest -m -i PERIOD_US -p P -D 4 -q` (P and the period: the
# diagram's fastest task, read from `rexy check`) and `rexy run DIAGRAM --duration 4
# --stats-json F`, and prints for each pair cyclictest's p99, the fastest task's p99 lateness,
# and their ratio (the goal: at most 1.5), with the load average before each pair. Both need
# SCHED_FIFO and /dev/cpu_dma_latency: run as root (or with the capabilities docs/
# execution-model.md lists). rt-tests is installed by apt-get where cyclictest is missing.
# REXY_BIN selects the rexy binary (default: a release build of this checkout). Measure when the
# machine is otherwise idle: other work on the CPUs shows in both columns, unequally.
set -euo pipefail
cd "$(dirname "$0")/.."

pairs=${1:-3}
diagram=${2:-diagrams/jog_robin2.toml}

if ! command -v cyclictest >/dev/null; then
    echo "installing rt-tests (cyclictest)" >&2
    apt-get install -y -q rt-tests >/dev/null || { apt-get update -q >/dev/null && apt-get install -y -q rt-tests >/dev/null; }
fi
if [[ -z "${REXY_BIN:-}" ]]; then
    cargo build --release -q -p rexy
    REXY_BIN=$PWD/target/release/rexy
fi

# The fastest task: the first `task` line of `rexy check` with the smallest period.
read -r task period_ms prio < <("$REXY_BIN" check "$diagram" |
    sed -n 's/^task \([^:]*\): period \([0-9.]*\) ms.*priority \([0-9]*\).*/\1 \2 \3/p' |
    sort -k2,2g | head -1)
interval_us=$(awk -v p="$period_ms" 'BEGIN { printf "%d", p * 1000 + 0.5 }')

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

echo "diagram $diagram: task $task, period $interval_us us, priority $prio; $(nproc) CPUs, $(uname -r)"
printf '%-5s %-16s %15s %15s %7s\n' pair load cyclictest_p99 rexy_p99 ratio
worst=0
for ((i = 1; i <= pairs; i++)); do
    load=$(cut -d' ' -f1-3 /proc/loadavg)
    # cyclictest -q prints a summary line per thread: "... Min: a Act: b Avg: c Max: d" in us,
    # and with --histogram the distribution; p99 comes from the histogram.
    cyclictest -m -i "$interval_us" -p "$prio" -D 4 -q --histogram=100000 --histfile="$tmp/hist" >/dev/null
    cyc_p99_us=$(awk '
        /^[0-9]/ { n[$1 + 0] = $2; total += $2 }
        END {
            target = total * 0.99; acc = 0
            for (us = 0; us < 100000; us++) { acc += n[us]; if (acc >= target) { print us; exit } }
        }' "$tmp/hist")
    "$REXY_BIN" run "$diagram" --duration 4 --stats-json "$tmp/stats.json" -q
    rexy_p99_us=$(python3 -c '
import json, sys
s = json.load(open(sys.argv[1]))
t = next(t for t in s["tasks"] if t["name"] == sys.argv[2])
print("%.1f" % (t["lateness_ns"]["p99"] / 1000))' "$tmp/stats.json" "$task")
    ratio=$(awk -v r="$rexy_p99_us" -v c="$cyc_p99_us" 'BEGIN { printf "%.2f", r / (c > 0 ? c : 1) }')
    worst=$(awk -v a="$worst" -v b="$ratio" 'BEGIN { print (b > a ? b : a) }')
    printf '%-5s %-16s %12s us %12s us %7s\n' "$i" "$load" "$cyc_p99_us" "$rexy_p99_us" "$ratio"
done
echo "worst ratio $worst (goal: at most 1.5); load average now $(cut -d' ' -f1-3 /proc/loadavg)"
