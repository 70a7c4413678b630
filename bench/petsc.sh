#!/usr/bin/env bash
# Times the course beam (linear) with tetfem's multigrid and with PETSc on 1 and 2
# processes, three runs each, all in one session, and prints one line per run.
#
#   bench/petsc.sh [SIZES...]      e.g. bench/petsc.sh 80x32x32 120x48x48
#
# Needs PETSc and Open MPI (Debian: apt-get install petsc-dev); builds the binary with
# `--features petsc`. The numbers come from each run's summary.json (times are rank 0's)
# and GNU time (peak memory of the largest process).
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(80x32x32 120x48x48)
cargo build --release -q -p tetfem-cli --features petsc
bin=$PWD/target/release/tetfem
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
mpirun="mpirun -n 2"
[ "$(id -u)" != 0 ] || mpirun="mpirun --allow-run-as-root -n 2"
one() {
  local name=$1
  shift
  /usr/bin/time -v "$@" --out "$out/$name" >"$out/$name.log" 2>&1
  python3 - "$out/$name" <<'PY'
import json, re, sys
d = json.load(open(sys.argv[1] + "/summary.json"))
rss = re.findall(r"Maximum resident set size \(kbytes\): (\d+)", open(sys.argv[1] + ".log").read())
w = d["wall_time_s"]
print(f"{sys.argv[1].rsplit('/', 1)[1]:<22} {d['solver']:<14} free {d['free_dofs']:>8} CG {d['cg_iterations']:>4} "
      f"set-up {w['factorization']:6.2f} s  solve {w['solve']:6.2f} s  total {w['total']:6.2f} s  "
      f"peak {d['peak_memory_bytes'] / 1e9:5.2f} GB (rank 0; largest process {max(map(int, rss)) / 1e6:5.2f} GB)")
PY
}
for size in "${sizes[@]}"; do
  IFS=x read -r nx ny nz <<<"$size"
  for run in 1 2 3; do
    args=(beam --quiet --vertices "$nx" "$ny" "$nz" --model linear --cg-rtol 1e-8)
    one "multigrid-$size-$run" "$bin" "${args[@]}" --solver amg
    one "petsc1-$size-$run" "$bin" "${args[@]}" --solver petsc
    one "petsc2-$size-$run" $mpirun "$bin" "${args[@]}" --solver petsc
  done
done
