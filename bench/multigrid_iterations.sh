#!/usr/bin/env bash
# Multigrid-preconditioned CG's iterations (to a relative residual of 1e-8) on the course
# beam's geometry as the mesh is refined, for ν = 0.3, 0.45 and 0.49 with 4-node tets and
# for 10-node tets: the hierarchy and CG alone (`multigrid_profile`), and 10-node runs
# through a scene (`order = 2`). One run each; iterations do not depend on the machine.
#
#   bench/multigrid_iterations.sh [SIZES...]     default 40x16x16 80x32x32 120x48x48 160x64x64
#   bench/multigrid_iterations.sh none           the 10-node runs only
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(40x16x16 80x32x32 120x48x48 160x64x64)
cargo build --release -q -p tetfem-solve --example multigrid_profile
cargo build --release -q -p tetfem-cli
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
printf '%-10s %-7s %5s %10s %8s %22s %7s\n' grid tets nu unknowns "CG its" levels "op.cplx"
for size in "${sizes[@]}"; do
  [ "$size" != none ] || continue
  IFS=x read -r nx ny nz <<<"$size"
  for nu in 0.3 0.45 0.49; do
    line=$(NU=$nu RUNS=1 target/release/examples/multigrid_profile "$nx" "$ny" "$nz" | grep '^run 0')
    its=$(echo "$line" | sed 's/.*(\([0-9]*\) iterations).*/\1/')
    levels=$(echo "$line" | sed 's/.*levels \(\[[^]]*\]\).*/\1/' | tr -d ' ')
    cplx=$(echo "$line" | sed 's/.*complexity //')
    n=$(echo "$levels" | tr -d '[' | cut -d, -f1)
    printf '%-10s %-7s %5s %10s %8s %22s %7s\n' "$size" 4-node "$nu" "$n" "$its" "$levels" "$cplx"
  done
done
# 10-node tets: the course beam's scene with order = 2, linear, multigrid.
for size in 20x8x8 40x16x16 60x24x24; do
  IFS=x read -r nx ny nz <<<"$size"
  sed -e "s/vertices = \[20, 8, 8\]/vertices = [$nx, $ny, $nz]/" -e '0,/^box = \(.*\)$/s//box = \1\norder = 2/' \
    -e 's/^model = \["linear", "nonlinear"\]/model = "linear"\nsolver = "multigrid"\ncg_rtol = 1e-8/' \
    data/scenes/beam.toml >"$out/beam.toml"
  target/release/tetfem run --quiet "$out/beam.toml" --out "$out/$size" >/dev/null
  s="$out/$size/summary.json"
  its=$(grep -o '"cg_iterations": [0-9]*' "$s" | head -n 1 | sed 's/.*: //')
  n=$(grep -o '"free": [0-9]*' "$s" | head -n 1 | sed 's/.*: //')
  printf '%-10s %-7s %5s %10s %8s\n' "$size" 10-node 0.45 "$n" "$its"
done
