#!/usr/bin/env bash
# Times a motion per step on the course beam's geometry (0.475 × 0.175 × 0.175 m, clamped
# at x = 0, 4,400 N suddenly on the bottom of its right half, E = 10 MPa, ν = 0.45,
# ρ = 1100 kg/m³), Newmark with dt = 2 ms (about 40 steps per period of its first bending
# mode), and prints one table: steps, Newton iterations a step, seconds a step (the
# stepping alone, from summary.json), the whole run and its peak memory.
#
#   bench/dynamics.sh [GRID:MODEL:SOLVER:STEPS ...]
#   e.g. bench/dynamics.sh 20x8x8:linear:direct:50 80x32x32:nonlinear:auto:3
#
# SOLVER is a scene's solver, or petscN: solver = "petsc" on N MPI processes (builds
# with `--features petsc`, which needs PETSc and Open MPI: apt-get install petsc-dev).
# Each case runs once in a fresh process. Needs only cargo and a POSIX shell.
set -euo pipefail
cd "$(dirname "$0")/.."
cases=("$@")
[ ${#cases[@]} -gt 0 ] || cases=(20x8x8:linear:direct:50 20x8x8:nonlinear:direct:50 \
  80x32x32:linear:direct:5 80x32x32:linear:auto:5 80x32x32:nonlinear:auto:3)
features=()
case " ${cases[*]}" in *:petsc*) features=(--features petsc) ;; esac
cargo build --release -q -p tetfem-cli "${features[@]}"
bin=$PWD/target/release/tetfem
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
printf '%-10s %-10s %-8s %9s %6s %12s %10s %9s %8s\n' grid model solver "free DOFs" steps "Newton/step" "s/step" "total s" peak
for c in "${cases[@]}"; do
  IFS=: read -r grid model solver steps <<<"$c"
  launch=()
  scene_solver=$solver
  if [[ $solver == petsc* ]]; then
    scene_solver=petsc
    launch=(mpirun -n "${solver#petsc}")
    [ "$(id -u)" != 0 ] || launch=(mpirun --allow-run-as-root --oversubscribe -n "${solver#petsc}")
  fi
  IFS=x read -r nx ny nz <<<"$grid"
  spacing=$(python3 -c "print(0.475 / ($nx - 1))")
  force=$(python3 -c "print(50 * (19 / ($nx - 1)) ** 2)")
  duration=$(python3 -c "print($steps * 0.002)")
  cat >"$out/$grid-$model-$solver.toml" <<TOML
[mesh]
box = { vertices = [$nx, $ny, $nz], spacing = $spacing }
[selection.clamp]
side = "x_min"
[selection.bottom_right]
box = { min = [0.225, -1, -1], max = [1, 1, 0] }
[selection.tip]
side = "x_max"
[[material]]
model = "neohookean"
youngs = 1e7
poisson = 0.45
density = 1100
[[fix]]
selection = "clamp"
[[load]]
selection = "bottom_right"
node_force = [0, 0, -$force]
[analysis]
model = "$model"
solver = "$scene_solver"
[dynamics]
integrator = "newmark"
dt = 0.002
duration = $duration
output_every = 1000
[output]
probe = "tip"
vtu = false
surface_stl = false
picture = false
TOML
  dir="$out/$grid-$model-$solver"
  /usr/bin/time -f %e -o "$dir.time" "${launch[@]}" "$bin" run --quiet "$out/$grid-$model-$solver.toml" --out "$dir" >/dev/null
  python3 - "$dir/summary.json" "$(cat "$dir.time")" "$grid" "$model" "$solver" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); a = s["analyses"][0]; d = a["dynamics"]
steps = d["steps_done"]
print(f"{sys.argv[3]:<10} {sys.argv[4]:<10} {sys.argv[5]:<8} {a['free_dofs']:>9} {steps:>6} "
      f"{a['newton_iterations'] / steps:>12.2f} {a['wall_time_s']['stepping'] / steps:>10.3f} "
      f"{float(sys.argv[2]):>9.2f} {s['peak_memory_bytes'] / 1e9:>6.2f}GB")
PY
done
