//! The mixed formulations' kernels behind the assembler's energy, force and stiffness:
//! the averaged nodal volume tet, the 10-node mean dilatation and linear pressure.

use super::{element_error, fixed_order_sum, Assembler, MixedData, Topology};
use crate::linear_pressure;
use crate::mixed::{self, Formulation, NodalState, NodalVolumes};
use crate::quadratic;
use crate::AssemblyError;
use crate::ElementOrder;
use nalgebra::Vector3;
use rayon::prelude::*;
use tetfem_material::VolumetricSplit;

/// Zeroes the matrix `values` (no partial tangent survives an error) and returns `err`.
fn fail(values: &mut [f64], err: AssemblyError) -> Result<(), AssemblyError> {
    values.par_chunks_mut(1 << 16).for_each(|c| c.fill(0.0));
    Err(err)
}

/// The mixed formulation's kernels (see [`Formulation`]).
impl Assembler {
    fn split<'a>(&self, mixed: &'a MixedData, e: usize) -> &'a VolumetricSplit {
        &mixed.splits[self.material_of[e] as usize]
    }

    fn nodal_state(&self, mixed: &MixedData, volumes: &NodalVolumes, x: &[f64]) -> NodalState {
        NodalState::new(volumes, &self.rest, &mixed.splits, &self.material_of, |e| self.element_positions(x, e))
    }

    fn quadratic_nodal_state(
        &self,
        mixed: &MixedData,
        volumes: &NodalVolumes,
        elements: &[[usize; quadratic::NODES]],
        x: &[f64],
    ) -> NodalState {
        NodalState::quadratic(volumes, &self.rest, &mixed.splits, &self.material_of, |e| {
            Self::quadratic_positions(elements, x, e)
        })
    }

    /// Σ_a (S_a/4) U(δ̄_a) and its rounding bound.
    fn bulk_energy(&self, mixed: &MixedData, volumes: &NodalVolumes, delta: &[f64], with_roundoff: bool) -> (f64, f64) {
        fixed_order_sum(volumes.len(), |a| {
            let u = &mixed.splits[volumes.material(a)].volumetric;
            let (share, delta) = (volumes.rest_share(a), delta[a]);
            let energy = u.energy(delta);
            (share * energy, if with_roundoff { share * u.energy_roundoff(delta, energy) } else { 0.0 })
        })
    }

    /// U''(δ̄_a) / m_a per volume node: the rank-one terms' coefficients.
    fn rank_one_coefficients(
        &self,
        mixed: &MixedData,
        volumes: &NodalVolumes,
        delta: &[f64],
    ) -> Result<Vec<f64>, AssemblyError> {
        (0..volumes.len())
            .into_par_iter()
            .map(|a| {
                let u = &mixed.splits[volumes.material(a)].volumetric;
                u.stiffness(delta[a])
                    .map(|k| k / volumes.rest_share(a))
                    .map_err(|err| element_error((volumes.first_element(a), err)))
            })
            .collect()
    }

    /// The volume nodes' pressures, or the error naming a tet of the first volume node
    /// whose averaged volume is inadmissible.
    fn nodal_pressures(
        &self,
        mixed: &MixedData,
        volumes: &NodalVolumes,
        state: &NodalState,
    ) -> Result<Vec<f64>, AssemblyError> {
        state.pressures(volumes, &mixed.splits).map_err(|(a, err)| element_error((volumes.first_element(a), err)))
    }

    /// Element `e`'s interior load at load factor `t`.
    fn interior_load(&self, e: usize, t: f64) -> Vector3<f64> {
        self.interior.get(e).map_or_else(Vector3::zeros, |b| b * t)
    }

    pub(super) fn mixed_energy_sum(&self, mixed: &MixedData, x: &[f64], t: f64, with_roundoff: bool) -> (f64, f64) {
        match (&self.topology, &mixed.nodal) {
            (Topology::Linear(_), Some(volumes)) => {
                let state = self.nodal_state(mixed, volumes, x);
                let shear = fixed_order_sum(self.counted, |e| {
                    let (m, f, v) =
                        (self.split(mixed, e).shear.as_ref(), &state.f[e], self.rest[e].volume * mixed.shear_share(e));
                    if v == 0.0 {
                        return (0.0, 0.0);
                    }
                    let psi = m.energy_density(f);
                    (v * psi, if with_roundoff { v * m.energy_density_roundoff(f, psi) } else { 0.0 })
                });
                let smoothed = mixed.faces.as_ref().map_or((0.0, 0.0), |d| {
                    fixed_order_sum(d.len(), |f| {
                        d.energy(f, self.split(mixed, d.first_tet(f)).shear.as_ref(), x, with_roundoff)
                    })
                });
                let bulk = self.bulk_energy(mixed, volumes, &state.delta, with_roundoff);
                (shear.0 + smoothed.0 + bulk.0, shear.1 + smoothed.1 + bulk.1)
            }
            (Topology::Quadratic { elements, .. }, Some(volumes)) => {
                let state = self.quadratic_nodal_state(mixed, volumes, elements, x);
                let shear = fixed_order_sum(self.counted, |e| {
                    let xe = Self::quadratic_positions(elements, x, e);
                    quadratic::element_energy(&self.rest[e], self.split(mixed, e).shear.as_ref(), &xe, |m, f| {
                        let psi = m.energy_density(f);
                        (psi, if with_roundoff { m.energy_density_roundoff(f, psi) } else { 0.0 })
                    })
                });
                let bulk = self.bulk_energy(mixed, volumes, &state.delta, with_roundoff);
                (shear.0 + bulk.0, shear.1 + bulk.1)
            }
            (Topology::Quadratic { elements, .. }, _) => fixed_order_sum(self.counted, |e| {
                let xe = Self::quadratic_positions(elements, x, e);
                let (rest, split) = (&self.rest[e], self.split(mixed, e));
                match mixed.formulation {
                    Formulation::LinearPressure => {
                        linear_pressure::energy(rest, split, &xe, &self.interior_load(e, t), with_roundoff)
                    }
                    _ => mixed::mean_dilatation_energy(rest, split, &xe, with_roundoff),
                }
            }),
            (Topology::Linear(_), None) => unreachable!("mixed 4-node tets always have vertex volumes"),
        }
    }

    pub(super) fn mixed_force(
        &self,
        mixed: &MixedData,
        x: &[f64],
        t: f64,
        out: &mut [f64],
    ) -> Result<(), AssemblyError> {
        match (&self.topology, &mixed.nodal) {
            (Topology::Linear(pattern), Some(volumes)) => {
                let state = self.nodal_state(mixed, volumes, x);
                let p = self.nodal_pressures(mixed, volumes, &state).inspect_err(|_| out.fill(0.0))?;
                pattern
                    .assemble_vector(&self.tets, out, |e, fe| {
                        let pe = volumes.element_mean(&p, e);
                        mixed::nodal_element_force(
                            &self.rest[e],
                            self.split(mixed, e),
                            &state.f[e],
                            pe,
                            mixed.shear_share(e),
                            fe,
                        )
                    })
                    .and_then(|()| match &mixed.faces {
                        Some(d) => d.add_force(|f| self.split(mixed, d.first_tet(f)).shear.as_ref(), x, out),
                        None => Ok(()),
                    })
            }
            (Topology::Quadratic { elements, pattern }, Some(volumes)) => {
                let state = self.quadratic_nodal_state(mixed, volumes, elements, x);
                let p = self.nodal_pressures(mixed, volumes, &state).inspect_err(|_| out.fill(0.0))?;
                pattern.assemble_vector(elements, out, |e, fe| {
                    let xe = Self::quadratic_positions(elements, x, e);
                    let pe = mixed::corner_values(&p, volumes.of_element(e));
                    mixed::continuous_pressure_force(&self.rest[e], self.split(mixed, e), &xe, &pe, fe)
                })
            }
            (Topology::Quadratic { elements, pattern }, _) => pattern.assemble_vector(elements, out, |e, fe| {
                let xe = Self::quadratic_positions(elements, x, e);
                let (rest, split) = (&self.rest[e], self.split(mixed, e));
                match mixed.formulation {
                    Formulation::LinearPressure => {
                        linear_pressure::force(rest, split, &xe, &self.interior_load(e, t), fe)
                    }
                    _ => mixed::mean_dilatation_force(rest, split, &xe, fe),
                }
            }),
            (Topology::Linear(_), None) => unreachable!("mixed 4-node tets always have vertex volumes"),
        }
        .map_err(element_error)
    }

    pub(super) fn mixed_stiffness(
        &self,
        mixed: &MixedData,
        x: &[f64],
        t: f64,
        values: &mut [f64],
    ) -> Result<(), AssemblyError> {
        match (&self.topology, &mixed.nodal) {
            (Topology::Linear(pattern), Some(volumes)) => {
                let state = self.nodal_state(mixed, volumes, x);
                let p = match self.nodal_pressures(mixed, volumes, &state) {
                    Ok(p) => p,
                    Err(err) => return fail(values, err),
                };
                let coefficient = match self.rank_one_coefficients(mixed, volumes, &state.delta) {
                    Ok(c) => c,
                    Err(err) => return fail(values, err),
                };
                pattern
                    .assemble_matrix(&self.tets, values, |e, ke| {
                        let pe = volumes.element_mean(&p, e);
                        mixed::nodal_element_stiffness(
                            &self.rest[e],
                            self.split(mixed, e),
                            &state.f[e],
                            pe,
                            mixed.shear_share(e),
                            ke,
                        )
                    })
                    .map_err(element_error)?;
                if let Some(d) = &mixed.faces {
                    d.add_stiffness(|f| self.split(mixed, d.first_tet(f)).shear.as_ref(), x, pattern, values)
                        .map_err(element_error)?;
                }
                let gradients = volumes.gradients(|e, c| {
                    let w = volumes.weight(e, c);
                    mixed::volume_gradient(&self.rest[e], &self.split(mixed, e).volumetric, &state.f[e], w)
                });
                volumes.add_rank_one(pattern, &coefficient, &gradients, values);
                Ok(())
            }
            (Topology::Quadratic { elements, pattern }, Some(volumes)) => {
                let state = self.quadratic_nodal_state(mixed, volumes, elements, x);
                let p = match self.nodal_pressures(mixed, volumes, &state) {
                    Ok(p) => p,
                    Err(err) => return fail(values, err),
                };
                let coefficient = match self.rank_one_coefficients(mixed, volumes, &state.delta) {
                    Ok(c) => c,
                    Err(err) => return fail(values, err),
                };
                pattern
                    .assemble_matrix(elements, values, |e, ke| {
                        let xe = Self::quadratic_positions(elements, x, e);
                        let pe = mixed::corner_values(&p, volumes.of_element(e));
                        mixed::continuous_pressure_stiffness(&self.rest[e], self.split(mixed, e), &xe, &pe, ke)
                    })
                    .map_err(element_error)?;
                let gradients = volumes.gradients(|e, corner| {
                    let xe = Self::quadratic_positions(elements, x, e);
                    mixed::continuous_pressure_gradient(&self.rest[e], &self.split(mixed, e).volumetric, &xe, corner)
                });
                volumes.add_rank_one(pattern, &coefficient, &gradients, values);
                Ok(())
            }
            (Topology::Quadratic { elements, pattern }, _) => pattern
                .assemble_matrix(elements, values, |e, ke| {
                    let xe = Self::quadratic_positions(elements, x, e);
                    let (rest, split) = (&self.rest[e], self.split(mixed, e));
                    match mixed.formulation {
                        Formulation::LinearPressure => {
                            linear_pressure::stiffness(rest, split, &xe, &self.interior_load(e, t), ke)
                        }
                        _ => mixed::mean_dilatation_stiffness(rest, split, &xe, ke),
                    }
                })
                .map_err(element_error),
            (Topology::Linear(_), None) => unreachable!("mixed 4-node tets always have vertex volumes"),
        }
    }

    /// Per element, the pressure p = U'(δ̄) that the bulk part of the mixed formulation
    /// carries (in Pa; the mean Cauchy stress of that part, positive in tension) and the
    /// bulk energy density the element holds (J/m³ of rest volume); `None` for the
    /// displacement formulation. For 4-node tets both are the means over the vertex
    /// volumes that hold the tet's volume (its interior corners), weighted by their shares
    /// of it, so the densities times the rest volumes sum to the bulk energy.
    ///
    /// # Errors
    /// [`AssemblyError::Inverted`] where an averaged volume is inadmissible.
    ///
    /// # Panics
    /// If `x` has the wrong length.
    #[track_caller]
    pub fn pressures(&self, x: &[f64]) -> Result<Option<Vec<(f64, f64)>>, AssemblyError> {
        self.pressures_at(x, 1.0)
    }

    /// [`pressures`](Self::pressures) with the [interior loads](Self::set_interior_loads)
    /// at load factor `t`.
    ///
    /// # Errors
    /// As [`pressures`](Self::pressures).
    ///
    /// # Panics
    /// If `x` has the wrong length.
    #[track_caller]
    pub fn pressures_at(&self, x: &[f64], t: f64) -> Result<Option<Vec<(f64, f64)>>, AssemblyError> {
        assert_eq!(x.len(), self.num_dofs(), "position vector length");
        let Some(mixed) = &self.mixed else { return Ok(None) };
        let per_element = match (&self.topology, &mixed.nodal) {
            (topology, Some(volumes)) => {
                let state = match topology {
                    Topology::Linear(_) => self.nodal_state(mixed, volumes, x),
                    Topology::Quadratic { elements, .. } => self.quadratic_nodal_state(mixed, volumes, elements, x),
                };
                let p = self.nodal_pressures(mixed, volumes, &state)?;
                let u: Vec<f64> = (0..volumes.len())
                    .into_par_iter()
                    .map(|a| mixed.splits[volumes.material(a)].volumetric.energy(state.delta[a]))
                    .collect();
                (0..self.tets.len())
                    .into_par_iter()
                    .map(|e| (volumes.element_mean(&p, e), volumes.element_mean(&u, e)))
                    .collect()
            }
            (Topology::Quadratic { elements, .. }, _) => (0..self.tets.len())
                .into_par_iter()
                .map(|e| {
                    let (rest, split) = (&self.rest[e], self.split(mixed, e));
                    let xe = Self::quadratic_positions(elements, x, e);
                    match mixed.formulation {
                        Formulation::LinearPressure => {
                            linear_pressure::pressure(rest, split, &xe, &self.interior_load(e, t))
                        }
                        _ => {
                            let u = &split.volumetric;
                            let delta = mixed::mean_volume_change(rest, u, &xe);
                            u.pressure(delta).map(|p| (p, u.energy(delta)))
                        }
                    }
                    .map_err(|err| element_error((e, err)))
                })
                .collect::<Result<Vec<_>, _>>()?,
            (Topology::Linear(_), None) => unreachable!("mixed 4-node tets always have vertex volumes"),
        };
        Ok(Some(per_element))
    }

    /// The face-smoothing domains of 4-node mixed tets.
    #[cfg(test)]
    pub(crate) fn face_domains(&self) -> Option<&crate::smoothing::FaceDomains> {
        self.mixed.as_ref().and_then(|m| m.faces.as_ref())
    }

    /// The shear/bulk split of element `e`'s material under the mixed formulation.
    pub(crate) fn mixed_split(&self, e: usize) -> Option<&VolumetricSplit> {
        self.mixed.as_ref().map(|m| self.split(m, e))
    }

    /// Whether the elements have interior DOFs, condensed out of every vector and matrix:
    /// the bubble of 10-node tets under [`Formulation::LinearPressure`].
    pub fn has_interior_dofs(&self) -> bool {
        self.order() == ElementOrder::Tet10 && self.formulation() == Formulation::LinearPressure
    }

    /// Sets the loads on the elements' interior DOFs at load factor 1: per element,
    /// ∫ f N_int dV for a body force f and the interior shape function N_int
    /// ([`bubble_shape`](crate::bubble_shape)). Without them a body force would miss its
    /// share on the interior DOFs, which costs an order of convergence in the energy norm;
    /// [`interior_body_force_load`](crate::interior_body_force_load) gives them for
    /// constant accelerations.
    /// Elements without interior DOFs ignore them. An empty vector removes them.
    ///
    /// # Panics
    /// If `loads` is neither empty nor one per element.
    #[track_caller]
    pub fn set_interior_loads(&mut self, loads: Vec<Vector3<f64>>) {
        assert!(loads.is_empty() || loads.len() == self.tets.len(), "one interior load per element");
        self.interior = loads;
    }

    /// The interior loads at load factor 1, one per element (empty: none).
    pub fn interior_loads(&self) -> &[Vector3<f64>] {
        &self.interior
    }

    /// The interior DOFs' displacements at `x` and load factor `t`: per element, the
    /// amplitude β of its bubble (the displacement at its centroid beyond the quadratic
    /// field's, u = Σ N_a u_a + N_int β), recovered by the same condensation as the
    /// energy; `None` where the elements have no interior DOFs.
    ///
    /// # Errors
    /// [`AssemblyError::Inverted`] for an inadmissible element.
    ///
    /// # Panics
    /// If `x` has the wrong length.
    #[track_caller]
    pub fn interior_displacements(&self, x: &[f64], t: f64) -> Result<Option<Vec<Vector3<f64>>>, AssemblyError> {
        assert_eq!(x.len(), self.num_dofs(), "position vector length");
        let (Some(mixed), Topology::Quadratic { elements, .. }) = (&self.mixed, &self.topology) else {
            return Ok(None);
        };
        if mixed.formulation != Formulation::LinearPressure {
            return Ok(None);
        }
        (0..self.tets.len())
            .into_par_iter()
            .map(|e| {
                let xe = Self::quadratic_positions(elements, x, e);
                linear_pressure::interior_displacement(
                    &self.rest[e],
                    self.split(mixed, e),
                    &xe,
                    &self.interior_load(e, t),
                )
                .map_err(|err| element_error((e, err)))
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }
}
