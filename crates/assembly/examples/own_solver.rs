//! A bar built in code, its stiffness matrix and load assembled by tetfem-assembly, and the
//! system solved by a conjugate-gradient loop of the caller's own: what a project with its
//! own mesh and its own solver does with this crate.
//!
//! The bar (length 2 m, 0.2 m × 0.2 m, E = 1 MPa, ν = 0) is clamped at x = 0 and pulled by
//! a uniform traction σ = 10 kPa on its end face; linear tets reproduce the uniform
//! stress exactly, so the end moves by σL/E = 2 cm to solver tolerance.
//!
//! `cargo run --release -p tetfem-assembly --example own_solver`

use std::sync::Arc;
use tetfem_assembly::{surface_traction_load, Assembler, DofMap, ReducedMatrix};
use tetfem_material::{Lame, LinearElastic};
use tetfem_mesh::{TetMesh, Vector3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (length, width, cells, youngs, traction) = (2.0, 0.2, 10, 1e6, 1e4);
    let h = length / cells as f64;
    // Vertices of a 1 × 1 × cells column of cubes; each cube split into the 6 tets around
    // its main diagonal (consistent across shared faces).
    let index = |i: usize, j: usize, k: usize| 4 * i + 2 * j + k;
    let mut vertices = Vec::new();
    for i in 0..=cells {
        for j in 0..2 {
            for k in 0..2 {
                vertices.push(Vector3::new(i as f64 * h, j as f64 * width, k as f64 * width));
            }
        }
    }
    let mut tets = Vec::new();
    for i in 0..cells {
        let corner = |b: [usize; 3]| index(i + b[0], b[1], b[2]);
        for axes in [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]] {
            let mut b = [0; 3];
            let mut tet = [corner(b); 4];
            for (n, &a) in axes.iter().enumerate() {
                b[a] = 1;
                tet[n + 1] = corner(b);
            }
            tets.push(tet);
        }
    }
    // TetMesh::new orients every tet positively and reports what it changed.
    let (mesh, report) = TetMesh::new(vertices, tets)?;
    println!("{} vertices, {} tets ({:?})", mesh.num_vertices(), mesh.num_tets(), report);

    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(Lame::from_youngs_poisson(youngs, 0.0)?)));
    let x0 = asm.rest_positions().to_vec();
    let dofs = DofMap::new(asm.num_dofs(), (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] == 0.0).map(|d| (d, 0.0)))?;
    // The end face x = L as outward triangles, loaded by the traction.
    let (a, b, c, d) = (index(cells, 0, 0), index(cells, 1, 0), index(cells, 1, 1), index(cells, 0, 1));
    let mut f = vec![0.0; asm.num_dofs()];
    surface_traction_load(&x0, &[[a, b, c], [a, c, d]], Vector3::new(traction, 0.0, 0.0), &mut f);

    let mut k = asm.new_stiffness();
    asm.stiffness(&x0, &mut k)?;
    let k = ReducedMatrix::new(&k, &dofs);
    let (u, iterations) = jacobi_cg(k.as_csmat(), &dofs.restrict(&f), 1e-12);
    let mut x = x0.clone();
    dofs.add_free(&mut x, &u, 1.0);

    let end: Vec<usize> = (0..mesh.num_vertices()).filter(|&v| x0[3 * v] == length).collect();
    let moved = end.iter().map(|&v| x[3 * v] - x0[3 * v]).sum::<f64>() / end.len() as f64;
    let exact = traction * length / youngs;
    println!(
        "end displacement {moved:.9} m, σL/E = {exact:.9} m, relative error {:.1e}; {iterations} CG iterations",
        (moved / exact - 1.0).abs()
    );
    Ok(())
}

/// Jacobi-preconditioned conjugate gradients on a symmetric positive definite CSR matrix.
fn jacobi_cg(a: &sprs::CsMat<f64>, b: &[f64], rtol: f64) -> (Vec<f64>, usize) {
    let n = b.len();
    let diag: Vec<f64> = (0..n).map(|i| *a.get(i, i).expect("stiffness diagonal")).collect();
    let dot = |p: &[f64], q: &[f64]| p.iter().zip(q).map(|(x, y)| x * y).sum::<f64>();
    let (mut x, mut r) = (vec![0.0; n], b.to_vec());
    let mut z: Vec<f64> = r.iter().zip(&diag).map(|(r, d)| r / d).collect();
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let target = rtol * dot(b, b).sqrt();
    for iteration in 1..=10 * n {
        let q: Vec<f64> = a.outer_iterator().map(|row| row.iter().map(|(j, v)| v * p[j]).sum()).collect();
        let alpha = rz / dot(&p, &q);
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * q[i];
        }
        if dot(&r, &r).sqrt() <= target {
            return (x, iteration);
        }
        z = r.iter().zip(&diag).map(|(r, d)| r / d).collect();
        let rz_new = dot(&r, &z);
        for i in 0..n {
            p[i] = z[i] + rz_new / rz * p[i];
        }
        rz = rz_new;
    }
    (x, 10 * n)
}
