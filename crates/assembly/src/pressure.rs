//! Follower pressure: a pressure on surfaces of the body that acts along their current
//! normals, so the load depends on the positions and has a load stiffness of its own.

use crate::{
    pressure_load, pressure_load_jacobian, quadratic_pressure_load, quadratic_pressure_load_jacobian, AssemblyError,
    StiffnessMatrix,
};

/// The faces of one pressurised surface, oriented outward.
#[derive(Debug, Clone, PartialEq)]
pub enum PressureFaces {
    /// Flat triangles `[a, b, c]` of 4-node tets.
    Linear(Vec<[usize; 3]>),
    /// 6-node faces of 10-node tets: the corners, then the nodes on ab, bc and ca (as
    /// [`QuadraticNodes::six_node_faces`](tetfem_mesh::QuadraticNodes::six_node_faces)
    /// gives them); they curve as the body deforms.
    Quadratic(Vec<[usize; 6]>),
}

/// Pressures on a list of surfaces, each following its deformed faces: the force on a face
/// is −p times its current area vector, shared among its nodes by [`pressure_load`]
/// (3-node faces) or [`quadratic_pressure_load`] (6-node faces).
///
/// Scaled by a load factor `t` (the fraction of the load applied in an incremental
/// solve), surface `i` carries pressure `t · pᵢ`. Surfaces are summed in the order they
/// were [`push`](Self::push)ed, each over its faces in order, so the bits are fixed.
///
/// Positions `x` are flat (`x[3·n + c]`) over all nodes of the assembler the faces belong
/// to: rest positions give the load a linear analysis applies, current ones the follower
/// load.
///
/// # Example
/// ```
/// use tetfem_assembly::{FollowerPressure, PressureFaces};
/// // One triangle in the z = 0 plane, normal +z, area 1/2, at half of 6 Pa.
/// let x = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
/// let mut load = FollowerPressure::new();
/// load.push(PressureFaces::Linear(vec![[0, 1, 2]]), 6.0);
/// let mut f = [0.0; 9];
/// load.add_force(&x, 0.5, &mut f);
/// assert_eq!(f, [0.0, 0.0, -0.5, 0.0, 0.0, -0.5, 0.0, 0.0, -0.5]);
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FollowerPressure {
    surfaces: Vec<(PressureFaces, f64)>,
}

impl FollowerPressure {
    /// No surfaces: a load that adds nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a surface carrying `pressure` (Pa; positive pushes against the outward normal).
    pub fn push(&mut self, faces: PressureFaces, pressure: f64) {
        self.surfaces.push((faces, pressure));
    }

    /// The surfaces and their pressures, in order.
    pub fn surfaces(&self) -> &[(PressureFaces, f64)] {
        &self.surfaces
    }

    /// Number of surfaces.
    pub fn len(&self) -> usize {
        self.surfaces.len()
    }

    /// Whether there are no surfaces.
    pub fn is_empty(&self) -> bool {
        self.surfaces.is_empty()
    }

    /// Adds the load at positions `x`, scaled by `load_factor`, into `out` (one entry per
    /// DOF, as `x`).
    ///
    /// # Panics
    /// If `out` and `x` differ in length, `x.len()` is not a multiple of 3, or a face names
    /// a node beyond `x`.
    #[track_caller]
    pub fn add_force(&self, x: &[f64], load_factor: f64, out: &mut [f64]) {
        for (faces, p) in &self.surfaces {
            match faces {
                PressureFaces::Linear(f) => pressure_load(x, f, load_factor * p, out),
                PressureFaces::Quadratic(f) => quadratic_pressure_load(x, f, load_factor * p, out),
            }
        }
    }

    /// The load's derivative ∂f/∂x at `x` and `load_factor`, as `(row, col, value)`
    /// triplets to be summed where they repeat ([`pressure_load_jacobian`],
    /// [`quadratic_pressure_load_jacobian`]), surface after surface. Every pair lies in one
    /// face, so in the stiffness pattern. Not symmetric unless the surfaces are closed.
    ///
    /// # Panics
    /// As [`add_force`](Self::add_force).
    #[track_caller]
    pub fn jacobian(&self, x: &[f64], load_factor: f64) -> Vec<(usize, usize, f64)> {
        self.surfaces
            .iter()
            .flat_map(|(faces, p)| match faces {
                PressureFaces::Linear(f) => pressure_load_jacobian(x, f, load_factor * p),
                PressureFaces::Quadratic(f) => quadratic_pressure_load_jacobian(x, f, load_factor * p),
            })
            .collect()
    }

    /// Adds the load stiffness −sym(∂f/∂x) into `k`: the symmetric part of the tangent of
    /// f_int + f_ext = 0 that the load contributes, next to K = −∂f_int/∂x. It is the
    /// exact tangent for closed surfaces; on open ones it drops the skew part, which keeps
    /// the tangent symmetric for a Cholesky solve at the cost of quadratic convergence.
    ///
    /// # Errors
    /// [`AssemblyError::OutsidePattern`] if a face's nodes share no element of the
    /// assembler `k` came from; `k` is then unchanged.
    ///
    /// # Panics
    /// As [`add_force`](Self::add_force).
    #[track_caller]
    pub fn add_load_stiffness(
        &self,
        x: &[f64],
        load_factor: f64,
        k: &mut StiffnessMatrix,
    ) -> Result<(), AssemblyError> {
        k.add_triplets(&self.jacobian(x, load_factor), -0.5, true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::{deformed, dense, irregular_mesh, materials, Lcg};
    use crate::Assembler;
    use tetfem_mesh::{QuadraticNodes, TetMesh};

    /// The faces of `mesh`'s boundary whose rest vertices all satisfy `pred`.
    fn faces_where(mesh: &TetMesh, pred: impl Fn(&nalgebra::Vector3<f64>) -> bool) -> Vec<[usize; 3]> {
        mesh.boundary_faces().into_iter().filter(|f| f.iter().all(|&v| pred(&mesh.vertices()[v]))).collect()
    }

    /// Two open surfaces (the x = max and z = max sides) at different pressures, and the
    /// whole closed boundary, on 4-node and 10-node tets of the jittered box, with the
    /// assembler and deformed positions of each order.
    fn cases() -> Vec<(&'static str, Assembler, Vec<f64>, FollowerPressure, FollowerPressure)> {
        let mesh = irregular_mesh();
        let q = QuadraticNodes::new(&mesh);
        let (_, material) = materials().pop().unwrap();
        let (lo, hi) = mesh.bounding_box();
        // Jitter is 0.02 of a 0.1 spacing, so the last layers are well separated.
        let x_max = faces_where(&mesh, |p| p.x > hi.x - 0.05);
        let z_max = faces_where(&mesh, |p| p.z > hi.z - 0.05);
        assert!(!x_max.is_empty() && !z_max.is_empty() && lo.x < hi.x);
        let closed = mesh.boundary_faces();
        let mut out = Vec::new();
        for order in [1, 2] {
            let wrap = |f: &[[usize; 3]]| match order {
                1 => PressureFaces::Linear(f.to_vec()),
                _ => PressureFaces::Quadratic(q.six_node_faces(&mesh, f).unwrap()),
            };
            let asm = match order {
                1 => Assembler::new(&mesh, material.clone()),
                _ => Assembler::quadratic(&mesh, &q, vec![material.clone()], vec![0; mesh.num_tets()]).unwrap(),
            };
            let x = deformed(&asm, 1.0);
            let mut open = FollowerPressure::new();
            open.push(wrap(&x_max), 4e4);
            open.push(wrap(&z_max), -1.5e4);
            let mut whole = FollowerPressure::new();
            whole.push(wrap(&closed), 3e4);
            out.push((if order == 1 { "4-node" } else { "10-node" }, asm, x, open, whole));
        }
        out
    }

    fn to_dense(n: usize, triplets: &[(usize, usize, f64)]) -> Vec<Vec<f64>> {
        let mut m = vec![vec![0.0; n]; n];
        for &(r, c, v) in triplets {
            m[r][c] += v;
        }
        m
    }

    /// ∂f/∂x applied to random directions v against the central difference of
    /// `add_force` along v, at load factor 0.7: exact up to roundoff for the 3-node load
    /// (quadratic in x), up to h² for the 6-node one (cubic).
    #[test]
    fn jacobian_matches_directional_differences_of_the_force() {
        let t = 0.7;
        let mut rng = Lcg(23);
        for (name, _, x, open, whole) in cases() {
            for (which, load) in [("open", &open), ("closed", &whole)] {
                let n = x.len();
                let jac = load.jacobian(&x, t);
                let scale = jac.iter().fold(0.0f64, |m, v| m.max(v.2.abs()));
                assert!(scale > 0.0);
                let h = 1e-6;
                for _ in 0..8 {
                    let v: Vec<f64> = (0..n).map(|_| rng.next()).collect();
                    let mut jv = vec![0.0; n];
                    for &(r, c, value) in &jac {
                        jv[r] += value * v[c];
                    }
                    let shifted = |s: f64| {
                        let xs: Vec<f64> = x.iter().zip(&v).map(|(a, b)| a + s * b).collect();
                        let mut f = vec![0.0; n];
                        load.add_force(&xs, t, &mut f);
                        f
                    };
                    let (fp, fm) = (shifted(h), shifted(-h));
                    let err = (0..n).fold(0.0f64, |m, r| m.max(((fp[r] - fm[r]) / (2.0 * h) - jv[r]).abs())) / scale;
                    assert!(err < 1e-7, "{name} {which}: J v vs FD {err:e}");
                }
            }
        }
    }

    /// A uniform pressure on a closed surface has no resultant, however it is deformed:
    /// Σ over the faces of ∫ n dA vanishes (both quadrature rules integrate it exactly).
    #[test]
    fn closed_surface_has_zero_total_force() {
        for (name, _, x, _, whole) in cases() {
            let mut f = vec![0.0; x.len()];
            whole.add_force(&x, 1.0, &mut f);
            let largest = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for c in 0..3 {
                let total: f64 = f.iter().skip(c).step_by(3).sum();
                assert!(total.abs() < 1e-12 * largest * f.len() as f64, "{name}: component {c} sums to {total:e}");
            }
            assert!(largest > 1.0, "{name}: the faces carry a load ({largest})");
        }
    }

    /// The same bits as the per-surface load functions summed surface after surface.
    #[test]
    fn bitwise_the_sum_of_the_load_functions_in_order() {
        let t = 0.3;
        for (name, _, x, open, _) in cases() {
            let mut expected = vec![0.5; x.len()];
            let mut expected_jac = Vec::new();
            for (faces, p) in open.surfaces() {
                match faces {
                    PressureFaces::Linear(f) => {
                        pressure_load(&x, f, t * p, &mut expected);
                        expected_jac.extend(pressure_load_jacobian(&x, f, t * p));
                    }
                    PressureFaces::Quadratic(f) => {
                        quadratic_pressure_load(&x, f, t * p, &mut expected);
                        expected_jac.extend(quadratic_pressure_load_jacobian(&x, f, t * p));
                    }
                }
            }
            let mut got = vec![0.5; x.len()];
            open.add_force(&x, t, &mut got);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&expected), "{name}");
            let jac = open.jacobian(&x, t);
            assert_eq!(jac.len(), expected_jac.len(), "{name}");
            assert!(jac
                .iter()
                .zip(&expected_jac)
                .all(|(a, b)| a.0 == b.0 && a.1 == b.1 && a.2.to_bits() == b.2.to_bits()));
        }
    }

    /// The load stiffness added to K is −sym(∂f/∂x); for a closed surface ∂f/∂x is itself
    /// symmetric, so nothing of it is dropped.
    #[test]
    fn load_stiffness_is_minus_the_symmetric_part() {
        for (name, asm, x, open, whole) in cases() {
            let n = x.len();
            let mut k0 = asm.new_stiffness();
            asm.stiffness(&x, &mut k0).unwrap();
            let base = dense(&k0);
            for (which, load) in [("open", &open), ("closed", &whole)] {
                let mut k = asm.new_stiffness();
                asm.stiffness(&x, &mut k).unwrap();
                load.add_load_stiffness(&x, 1.0, &mut k).unwrap();
                let got = dense(&k);
                let jac = to_dense(n, &load.jacobian(&x, 1.0));
                let scale = base.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
                let (mut err, mut skew): (f64, f64) = (0.0, 0.0);
                for r in 0..n {
                    for c in 0..n {
                        err = err.max((got[r][c] - base[r][c] + 0.5 * (jac[r][c] + jac[c][r])).abs() / scale);
                        skew = skew.max((jac[r][c] - jac[c][r]).abs() / scale);
                    }
                }
                assert!(err < 1e-14, "{name} {which}: K + sym(J) off by {err:e}");
                if which == "closed" {
                    assert!(skew < 1e-12, "{name}: closed-surface jacobian skew {skew:e}");
                } else {
                    assert!(skew > 1e-6, "{name}: open-surface jacobian is not symmetric ({skew:e})");
                }
            }
        }
    }
}
