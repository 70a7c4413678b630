#!/usr/bin/env python3
"""Solve the system `crates/solve/examples/multigrid_system.rs` wrote with pyamg's
smoothed aggregation (rigid-body modes as near-null space, CG to a relative residual of
1e-8) and print its numbers next to tetfem's.

    cargo run --release -p tetfem-solve --example multigrid_system -- 40 16 16 0.45 /tmp/sys
    python3 bench/pyamg_compare.py /tmp/sys

Needs numpy, scipy and pyamg (`pip install pyamg`).
"""
import sys
import time

import numpy as np
import pyamg
import scipy.io


def rigid_body_modes(coords):
    """Six columns: three translations and three rotations about the origin, on the
    free DOFs given as (x, y, z, component)."""
    x, y, z, c = coords[:, 0], coords[:, 1], coords[:, 2], coords[:, 3].astype(int)
    b = np.zeros((len(coords), 6))
    for k in range(3):
        b[c == k, k] = 1.0
    # Rotation about z: (−y, x, 0); about x: (0, −z, y); about y: (z, 0, −x).
    b[c == 0, 3], b[c == 1, 3] = -y[c == 0], x[c == 1]
    b[c == 1, 4], b[c == 2, 4] = -z[c == 1], y[c == 2]
    b[c == 0, 5], b[c == 2, 5] = z[c == 0], -x[c == 2]
    return b


def run(a, b, modes, smoother):
    """pyamg's hierarchy with `smoother` (pre and post), and CG with it."""
    start = time.perf_counter()
    # As tetfem's: a direct solve (sparse LU here) below 3000 unknowns.
    ml = pyamg.smoothed_aggregation_solver(
        a, B=modes, symmetry="symmetric", max_coarse=3000, coarse_solver="splu",
        presmoother=smoother, postsmoother=smoother)
    setup = time.perf_counter() - start
    residuals = []
    start = time.perf_counter()
    x = ml.solve(b, tol=1e-8, accel="cg", maxiter=1000, residuals=residuals)
    solve = time.perf_counter() - start
    rel = np.linalg.norm(b - a @ x) / np.linalg.norm(b)
    print(f"pyamg {pyamg.__version__} ({smoother[0]}): free_dofs {a.shape[0]} levels {len(ml.levels)} "
          f"sizes {[lv.A.shape[0] for lv in ml.levels]} operator_complexity {ml.operator_complexity():.3f} "
          f"iterations {len(residuals) - 1} setup_s {setup:.3f} solve_s {solve:.3f} relative_residual {rel:.1e}")


def main(path):
    a = scipy.io.mmread(f"{path}/K.mtx").tocsr()
    b = np.loadtxt(f"{path}/b.txt")
    modes = rigid_body_modes(np.loadtxt(f"{path}/coords.txt"))
    # pyamg's default smoother (symmetric block Gauss-Seidel), and the kind tetfem uses
    # (Chebyshev of degree 2).
    run(a, b, modes, ("block_gauss_seidel", {"sweep": "symmetric"}))
    run(a, b, modes, ("chebyshev", {"degree": 2}))
    print("tetfem: " + open(f"{path}/tetfem.txt").read().replace("\n", " "))


if __name__ == "__main__":
    main(sys.argv[1])
