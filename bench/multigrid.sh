#!/usr/bin/env bash
# The multigrid solver's targets, all in one session, one table: the course beam (linear,
# `--solver amg --cg-rtol 1e-8`) at 80×32×32, 120×48×48 and 160×64×64; the 80×32×32
# beam through a scene (`solver = "multigrid"`); the direct solver and IC(0)-CG on the
# same 80×32×32 beam; and the Neo-Hookean 80×32×32 beam with multigrid inside Newton.
# Each case runs RUNS times (3) in fresh processes, alternating cases run by run, and the
# table gives the median of each column (iterations and memory vary little).
#
#   bench/multigrid.sh                 everything (about 6 minutes on 2 cores)
#   CASES="amg80 direct80" bench/multigrid.sh
#
# Needs only cargo and a POSIX shell.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${RUNS:-3}
cases=${CASES:-"amg80 scene80 amg120 amg160 direct80 ic80 nh80"}
cargo build --release -q -p tetfem-cli
bin=target/release/tetfem
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
field() { grep -o "\"$1\": [-0-9.eE+]*" "$2" | head -n 1 | sed 's/.*: //'; }
# The run's total time: the last "total" (a scene's summary also has a DOF total).
total() { grep -o '"total": [-0-9.eE+]*' "$1" | tail -n 1 | sed 's/.*: //'; }

# The course beam's scene at 80×32×32, linear, multigrid.
sed -e 's/vertices = \[20, 8, 8\]/vertices = [80, 32, 32]/' -e 's/^model = \["linear", "nonlinear"\]/model = "linear"\nsolver = "multigrid"\ncg_rtol = 1e-8/' \
  -e 's/^probe = "tip"//' data/scenes/beam.toml >"$out/beam80.toml"

run_case() { # case run → summary path
  local c=$1 dir="$out/$1-$2"
  case $c in
    amg80) "$bin" beam --quiet --vertices 80 32 32 --model linear --solver amg --cg-rtol 1e-8 --out "$dir" ;;
    amg120) "$bin" beam --quiet --vertices 120 48 48 --model linear --solver amg --cg-rtol 1e-8 --out "$dir" ;;
    amg160) "$bin" beam --quiet --vertices 160 64 64 --model linear --solver amg --cg-rtol 1e-8 --out "$dir" ;;
    direct80) "$bin" beam --quiet --vertices 80 32 32 --model linear --solver direct --out "$dir" ;;
    ic80) "$bin" beam --quiet --vertices 80 32 32 --model linear --solver cg --cg-rtol 1e-8 --out "$dir" ;;
    nh80) "$bin" beam --quiet --vertices 80 32 32 --model neohookean --solver amg --out "$dir" ;;
    scene80) "$bin" run --quiet "$out/beam80.toml" --out "$dir" ;;
  esac >/dev/null
  find "$dir" -name 'summary.json' | head -n 1
}

for r in $(seq "$runs"); do
  for c in $cases; do
    s=$(run_case "$c" "$r")
    printf '%s %s %s %s %s %s %s\n' "$c" "$(total "$s")" "$(field factorization "$s")" \
      "$(field solve "$s")" "$(field output "$s")" "$(field cg_iterations "$s")" \
      "$(field peak_memory_bytes "$s")" >>"$out/rows"
    if [ "$c" != scene80 ]; then rm -rf "$out/$c-$r"; fi
  done
done

median() { sort -g | awk '{v[NR] = $1} END {print v[int((NR + 1) / 2)]}'; }
printf '%-9s %5s %9s %12s %9s %9s %7s %9s   %s\n' case runs total "set-up|factor" solve output "CG its" peak "totals"
for c in $cases; do
  col() { awk -v c="$c" -v k="$1" '$1 == c {print $k}' "$out/rows" | median; }
  all=$(awk -v c="$c" '$1 == c {printf "%.2f ", $2}' "$out/rows")
  printf '%-9s %5s %8.2fs %11.2fs %8.2fs %8.2fs %7s %7.2fGB   %s\n' "$c" "$runs" "$(col 2)" "$(col 3)" "$(col 4)" \
    "$(col 5)" "$(col 6)" "$(echo "$(col 7)" | awk '{print $1 / 1e9}')" "$all"
done
