#!/usr/bin/env bash
# Runs every reader's fuzz target for SECONDS (default 30) on its seed corpus (test/fuzz/corpus/FORMAT), two at a
# time. New inputs go to BUILD/corpus/FORMAT, never into the repository; a crash leaves its input in
# BUILD/artifacts/ and fails the run. Usage: run.sh BUILD [SECONDS]   (BUILD: a -DBAYESMESH_FUZZ=ON build)
set -euo pipefail
build=$(cd "$1" && pwd)
seconds=${2:-30}
seeds="$(cd "$(dirname "$0")" && pwd)/corpus"
mkdir -p "$build/artifacts"
run_one() {
  local format=$1
  mkdir -p "$build/corpus/$format"
  if "$build/bin/fuzz_$format" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
       -artifact_prefix="$build/artifacts/${format}_" "$build/corpus/$format" "$seeds/$format" \
       >"$build/fuzz_$format.log" 2>&1; then
    echo "fuzz_$format: $(grep -m1 -o 'stat::number_of_executed_units: *[0-9]*' "$build/fuzz_$format.log" |
                          grep -o '[0-9]*$') runs, no finding"
  else
    echo "fuzz_$format: FAILED (input in $build/artifacts/, log $build/fuzz_$format.log)"
    tail -n 40 "$build/fuzz_$format.log"
    return 1
  fi
}
formats=(pcd ply xyz off conf obj stl vtk)
status=0
for ((i = 0; i < ${#formats[@]}; i += 2)); do
  run_one "${formats[i]}" & first=$!
  second=""
  if ((i + 1 < ${#formats[@]})); then run_one "${formats[i + 1]}" & second=$!; fi
  wait "$first" || status=1
  if [[ -n "$second" ]]; then wait "$second" || status=1; fi
done
exit $status
