#!/usr/bin/env bash
# rexy's JOG step beside Orocos KDL's FK + Jacobian + ChainIkSolverVel_pinv_nso, on the same
# robot (default: the KUKA LBR iiwa 7 in tests/kdl/robots/iiwa7), on this machine, one after
# the other. Prints both figures and the ratio rexy / KDL (issue 8 asks <= 0.10).
#
#   tools/kdl/bench.sh                 # 100000 steps, best of 3 runs of each
#   STEPS=20000 REPEAT=1 tools/kdl/bench.sh
#   ROBOT=tests/kdl/robots/proto7 tools/kdl/bench.sh
#   REXY_BIN=/path/to/rexy tools/kdl/bench.sh   # skip the cargo build, use that binary
#   REXY_ARGS=--optimize tools/kdl/bench.sh      # extra arguments for rexy bench jog
#
# Needs g++, pkg-config and liborocos-kdl-dev (Debian), cargo for the rexy release build.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
cd "$root"

steps="${STEPS:-100000}"
repeat="${REPEAT:-3}"
robot="${ROBOT:-tests/kdl/robots/iiwa7}"
ctrl_dofs="${CTRL_DOFS:-6}"
read -r -a rexy_args <<<"${REXY_ARGS:-}"
target="${CARGO_TARGET_DIR:-$root/target}"
build="$target/kdl-bench"

dh="$robot/dh.csv"
comp="$robot/comp.csv"
limits="$robot/limits.csv"
for f in "$dh" "$comp" "$limits"; do
    [[ -f "$f" ]] || { echo "error: $f: no such file (ROBOT=$robot)" >&2; exit 2; }
done

# --- build the KDL side: g++ -O2, flags from pkg-config (Debian's orocos-kdl.pc)
mkdir -p "$build"
if pkg-config --exists orocos-kdl; then
    kdl_cflags="$(pkg-config --cflags orocos-kdl)"
    kdl_libs="$(pkg-config --libs orocos-kdl)"
else
    kdl_cflags="-I/usr/include/eigen3"
    kdl_libs="-lorocos-kdl"
fi
# shellcheck disable=SC2086  # the flags are word lists
g++ -O2 -std=c++17 $kdl_cflags "$here/kdl_bench.cpp" -o "$build/kdl_bench" $kdl_libs

# --- build the rexy side: release binary
if [[ -n "${REXY_BIN:-}" ]]; then
    rexy="$REXY_BIN"
else
    cargo build --release -q -p rexy
    rexy="$target/release/rexy"
fi

json_field() { # json_field FIELD  (one JSON object on stdin)
    python3 -c 'import json, sys; print(json.load(sys.stdin)[sys.argv[1]])' "$1"
}
best() { sort -g | head -n1; }

kdl_runs=()
rexy_runs=()
for ((i = 0; i < repeat; i++)); do
    kdl_json="$("$build/kdl_bench" --dh "$dh" --comp "$comp" --limits "$limits" --steps "$steps")"
    kdl_runs+=("$(json_field ns_per_step <<<"$kdl_json")")
    rexy_json="$("$rexy" bench jog --dh "$dh" --comp "$comp" --limits "$limits" \
        --ctrl-dofs "$ctrl_dofs" --steps "$steps" ${rexy_args[@]+"${rexy_args[@]}"})"
    rexy_runs+=("$(json_field ns_per_step <<<"$rexy_json")")
done
kdl_ns="$(printf '%s\n' "${kdl_runs[@]}" | best)"
rexy_ns="$(printf '%s\n' "${rexy_runs[@]}" | best)"

echo "robot: $robot  steps: $steps  runs: $repeat (best of each shown)"
echo "KDL  (FK + Jacobian + ChainIkSolverVel_pinv_nso): ${kdl_ns} ns/step   last run: $kdl_json"
echo "rexy (bench jog --ctrl-dofs $ctrl_dofs ${REXY_ARGS:-}): ${rexy_ns} ns/step   last run: $rexy_json"
python3 - "$rexy_ns" "$kdl_ns" <<'EOF'
import sys
rexy, kdl = float(sys.argv[1]), float(sys.argv[2])
ratio = rexy / kdl
verdict = "meets" if ratio <= 0.10 else "does NOT meet"
print(f"ratio rexy/KDL: {ratio:.3f} (KDL is {kdl / rexy:.1f}x rexy's time); "
      f"{verdict} the <= 0.10 target")
EOF
