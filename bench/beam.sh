#!/usr/bin/env bash
# Times `tetfem beam` per stage at the course beam sizes and prints one table.
#
#   bench/beam.sh [MODEL] [SIZES...]     e.g. bench/beam.sh linear 20x8x8 40x16x16 80x32x32
#   SOLVER=cg bench/beam.sh linear ...   the same with conjugate gradients (direct, cg, cg-jacobi)
#
# Each size runs once in a fresh process (so peak memory is that run's own); the numbers
# come from the run's summary.json. Needs only cargo and a POSIX shell.
set -euo pipefail
cd "$(dirname "$0")/.."
model=${1:-linear}
shift || true
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(20x8x8 40x16x16 80x32x32)
cargo build --release -q -p tetfem-cli
bin=target/release/tetfem
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
field() { grep -o "\"$1\": [-0-9.eE+]*" "$2" | head -n 1 | sed 's/.*: //'; }
solver=${SOLVER:-direct}
printf '%-10s %-10s %-9s %9s %10s %9s %12s %9s %9s %10s %7s %8s\n' \
  grid model solver "free DOFs" "assembly" "analysis" "factorize" "solve" "total" "nnz(L|M)" "peak" "CG its"
for size in "${sizes[@]}"; do
  IFS=x read -r nx ny nz <<<"$size"
  "$bin" beam --quiet --model "$model" --solver "$solver" --vertices "$nx" "$ny" "$nz" --out "$out/$size" >/dev/null
  s="$out/$size/summary.json"
  peak=$(field peak_memory_bytes "$s")
  printf '%-10s %-10s %-9s %9s %9.3fs %8.3fs %11.3fs %8.3fs %8.3fs %10s %5.2fGB %8s\n' "$size" "$model" "$solver" \
    "$(field free_dofs "$s")" "$(field assembly "$s")" "$(field analysis "$s")" \
    "$(field factorization "$s")" "$(field solve "$s")" "$(field total "$s")" \
    "$(field factor_nonzeros "$s")" "$(echo "$peak" | awk '{print $1/1e9}')" "$(field cg_iterations "$s")"
done
