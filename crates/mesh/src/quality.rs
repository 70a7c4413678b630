use crate::TetMesh;
use nalgebra::Vector3;
use rayon::prelude::*;

/// The six edges of a tet as local vertex pairs `(i, j)`, each followed by the two
/// vertices `(k, l)` off that edge, in the order of [`TetMesh::dihedral_angles`].
const EDGES: [[usize; 4]; 6] = [[0, 1, 2, 3], [0, 2, 1, 3], [0, 3, 1, 2], [1, 2, 0, 3], [1, 3, 0, 2], [2, 3, 0, 1]];

/// Summary of the element quality of a whole mesh, from [`TetMesh::quality`].
///
/// Where several tets share the worst value exactly, the lowest tet index is reported.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct QualityStats {
    /// Smallest interior dihedral angle over all tets, in degrees.
    pub min_dihedral_deg: f64,
    /// Largest interior dihedral angle over all tets, in degrees.
    pub max_dihedral_deg: f64,
    /// The tet holding the smallest dihedral angle (every badly shaped tet, sliver, needle
    /// or cap, has one near zero).
    pub worst_dihedral_tet: usize,
    /// Largest [`TetMesh::aspect_ratio`] over all tets.
    pub max_aspect_ratio: f64,
    /// The tet with the largest aspect ratio.
    pub worst_aspect_tet: usize,
    /// Mean aspect ratio over all tets.
    pub mean_aspect_ratio: f64,
    /// Smallest tet volume.
    pub min_volume: f64,
    /// The tet with the smallest volume.
    pub min_volume_tet: usize,
    /// Largest tet volume.
    pub max_volume: f64,
}

impl TetMesh {
    /// The six interior dihedral angles of tet `t`, in radians, at its edges
    /// `(0,1), (0,2), (0,3), (1,2), (1,3), (2,3)` (local vertex numbers, in that order).
    ///
    /// A regular tet has all six equal to `arccos(1/3) ≈ 70.53°`.
    ///
    /// # Panics
    /// If `t` is not a tet index of this mesh.
    #[track_caller]
    pub fn dihedral_angles(&self, t: usize) -> [f64; 6] {
        let p = self.scaled_corners(t);
        EDGES.map(|[i, j, k, l]| {
            let e = p[j] - p[i];
            let (u, w) = (p[k] - p[i], p[l] - p[i]);
            // e×u and e×w are the faces' in-plane directions perpendicular to the edge,
            // turned by 90°; their cross product is e·det[e, u, w]. atan2 stays accurate
            // at angles near 0 and 180°, where acos of a dot product loses half the digits.
            let eu = e.cross(&u);
            f64::atan2(e.norm() * eu.dot(&w).abs(), eu.dot(&e.cross(&w)))
        })
    }

    /// The aspect ratio of tet `t`: `R / (3 r)`, with `R` its circumradius and `r` its
    /// inradius.
    ///
    /// The factor 3 normalizes the radius ratio so that a regular tet gives exactly 1 (up
    /// to roundoff); every other tet gives more, and slivers, whose four vertices lie near
    /// a common circle, give arbitrarily large values. The right-corner tet
    /// `(0, e₁, e₂, e₃)` gives `(1 + √3) / 2 ≈ 1.366`.
    ///
    /// # Panics
    /// If `t` is not a tet index of this mesh.
    #[track_caller]
    pub fn aspect_ratio(&self, t: usize) -> f64 {
        let [_, a, b, c] = self.scaled_corners(t);
        let six_v = a.dot(&b.cross(&c)).abs();
        // Circumcentre relative to corner 0, the classic closed form.
        let centre = (b.cross(&c) * a.norm_squared() + c.cross(&a) * b.norm_squared() + a.cross(&b) * c.norm_squared())
            / (2.0 * six_v);
        let mut areas = [a.cross(&b).norm(), b.cross(&c).norm(), c.cross(&a).norm(), (b - a).cross(&(c - a)).norm()];
        // Summing sorted areas makes congruent tets give bitwise equal ratios whatever
        // their vertex order, so ties in `quality` resolve predictably.
        areas.sort_unstable_by(f64::total_cmp);
        let area = areas.iter().sum::<f64>() / 2.0;
        // r = 3V / A = 6V / (2A), so R / (3r) = 2 A R / (3 · 6V).
        2.0 * area * centre.norm() / (3.0 * six_v)
    }

    /// The smallest of each tet's six [dihedral angles](Self::dihedral_angles), in
    /// radians; tets in parallel.
    pub fn min_dihedral_angles(&self) -> Vec<f64> {
        (0..self.num_tets())
            .into_par_iter()
            .map(|t| self.dihedral_angles(t).iter().copied().fold(f64::INFINITY, f64::min))
            .collect()
    }

    /// Dihedral angle, aspect ratio and volume extremes over all tets.
    pub fn quality(&self) -> QualityStats {
        let mut stats = QualityStats {
            min_dihedral_deg: f64::INFINITY,
            max_dihedral_deg: f64::NEG_INFINITY,
            worst_dihedral_tet: 0,
            max_aspect_ratio: f64::NEG_INFINITY,
            worst_aspect_tet: 0,
            mean_aspect_ratio: 0.0,
            min_volume: f64::INFINITY,
            min_volume_tet: 0,
            max_volume: f64::NEG_INFINITY,
        };
        let mut aspect_sum = 0.0;
        // Each tet's measures in parallel, then summed and compared in tet order.
        let measures: Vec<(f64, f64, f64, f64)> = (0..self.num_tets())
            .into_par_iter()
            .map(|t| {
                let angles = self.dihedral_angles(t);
                let lo = angles.iter().copied().fold(f64::INFINITY, f64::min).to_degrees();
                let hi = angles.iter().copied().fold(f64::NEG_INFINITY, f64::max).to_degrees();
                (lo, hi, self.aspect_ratio(t), self.tet_volume(t))
            })
            .collect();
        // Strict comparisons keep the first (lowest-index) tet of an exact tie.
        for (t, &(lo, hi, aspect, volume)) in measures.iter().enumerate() {
            if lo < stats.min_dihedral_deg {
                stats.min_dihedral_deg = lo;
                stats.worst_dihedral_tet = t;
            }
            stats.max_dihedral_deg = stats.max_dihedral_deg.max(hi);
            aspect_sum += aspect;
            if aspect > stats.max_aspect_ratio {
                stats.max_aspect_ratio = aspect;
                stats.worst_aspect_tet = t;
            }
            if volume < stats.min_volume {
                stats.min_volume = volume;
                stats.min_volume_tet = t;
            }
            stats.max_volume = stats.max_volume.max(volume);
        }
        stats.mean_aspect_ratio = aspect_sum / self.num_tets() as f64;
        stats
    }

    /// Corners of tet `t` relative to its first vertex, scaled by a power of two to O(1).
    ///
    /// Every quality measure is scale invariant, but products of four edge lengths under-
    /// or overflow at extreme coordinate scales; a power of two rescales without roundoff.
    #[track_caller]
    fn scaled_corners(&self, t: usize) -> [Vector3<f64>; 4] {
        let [a, b, c, d] = self.tets()[t].map(|i| self.vertices()[i]);
        let edges = [b - a, c - a, d - a];
        let largest = edges.iter().map(|e| e.amax()).fold(0.0, f64::max);
        let exponent = if largest > 0.0 { (largest.log2().floor() as i64).clamp(-1000, 1000) } else { 0 };
        let scale = f64::from_bits(((1023 - exponent) as u64) << 52);
        [Vector3::zeros(), edges[0] * scale, edges[1] * scale, edges[2] * scale]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{box_mesh, BoxSplit};

    fn single(vertices: Vec<Vector3<f64>>) -> TetMesh {
        TetMesh::new(vertices, vec![[0, 1, 2, 3]]).unwrap().0
    }

    fn regular(scale: f64) -> TetMesh {
        let v = [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]];
        single(v.iter().map(|p| Vector3::from(*p) * scale).collect())
    }

    const REGULAR_DEG: f64 = 70.528_779_365_509_31; // arccos(1/3)
    const CORNER_DEG: f64 = 54.735_610_317_245_35; // arccos(1/√3) = arctan(√2)

    #[test]
    fn regular_tet_is_ideal_at_every_scale() {
        assert!(((1.0f64 / 3.0).acos().to_degrees() - REGULAR_DEG).abs() < 1e-12);
        assert!(((1.0f64 / 3f64.sqrt()).acos().to_degrees() - CORNER_DEG).abs() < 1e-12);
        // ±90 decades: volumes near the ends of the range TetMesh accepts.
        for scale in [1e-90, 1e-3, 1.0, 7.5, 1e90] {
            let mesh = regular(scale);
            for a in mesh.dihedral_angles(0) {
                assert!((a.to_degrees() - REGULAR_DEG).abs() < 1e-12, "scale {scale}: {}", a.to_degrees());
            }
            assert!((mesh.aspect_ratio(0) - 1.0).abs() < 1e-14, "scale {scale}: {}", mesh.aspect_ratio(0));
        }
    }

    #[test]
    fn right_corner_tet_angles() {
        let mesh = single(vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()]);
        let deg = mesh.dihedral_angles(0).map(f64::to_degrees);
        // Edges at the origin are the axes (right angles); the others are the hypotenuses.
        let expected = [90.0, 90.0, 90.0, CORNER_DEG, CORNER_DEG, CORNER_DEG];
        for (got, want) in deg.iter().zip(expected) {
            assert!((got - want).abs() < 1e-12, "{deg:?}");
        }
        let sqrt3 = 3f64.sqrt();
        assert!((mesh.aspect_ratio(0) - (1.0 + sqrt3) / 2.0).abs() < 1e-14);
    }

    #[test]
    fn sliver_has_a_huge_aspect_ratio() {
        // Four points near the unit circle, lifted by h: R = √(1 + h²/4), A = 4√(1 + h²),
        // 6V = 4h, so R / (3r) = 2 A R / (3 · 6V) = 2√(1 + h²/4)·√(1 + h²) / (3h).
        let h = 1e-3;
        let mesh = single(vec![
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(-1.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, h),
            Vector3::new(0.0, -1.0, h),
        ]);
        let expected = 2.0 * (1.0 + h * h / 4.0).sqrt() * (1.0 + h * h).sqrt() / (3.0 * h);
        let aspect = mesh.aspect_ratio(0);
        assert!(aspect > 100.0);
        assert!((aspect - expected).abs() < 1e-9 * expected, "{aspect} vs {expected}");
        // Its dihedral angles at the two "diagonals" ab and cd are nearly 180°, the others near 0.
        let q = mesh.quality();
        assert!(q.min_dihedral_deg < 0.2 && q.max_dihedral_deg > 179.8, "{q:?}");
    }

    #[test]
    fn box_stats_for_both_splits() {
        // Each cube splits into four corner tets congruent to (0, e₁, e₂, e₃)·h (dihedral
        // angles 90° at the three axis edges and arccos(1/√3) = 54.74° at the three face
        // diagonals, volume h³/6) and one regular tet of edge h√2 (70.53° everywhere,
        // volume h³/3, it is tet 2 of each cube). Aspect ratios: (1 + √3)/2 for corner tets
        // and 1 for the regular one, so the mean is (4·(1 + √3)/2 + 1)/5 = (3 + 2√3)/5.
        let sqrt3 = 3f64.sqrt();
        let h = 0.5;
        for split in [BoxSplit::Conforming, BoxSplit::Legacy5] {
            let mesh = box_mesh([4, 3, 3], h, split).unwrap();
            let q = mesh.quality();
            assert!((q.min_dihedral_deg - CORNER_DEG).abs() < 1e-12, "{split:?} {q:?}");
            assert!((q.max_dihedral_deg - 90.0).abs() < 1e-12, "{split:?} {q:?}");
            // Tet 0 is a corner tet, and all corner tets tie exactly on this grid.
            assert_eq!(q.worst_dihedral_tet, 0);
            assert!((q.max_aspect_ratio - (1.0 + sqrt3) / 2.0).abs() < 1e-14);
            assert_eq!(q.worst_aspect_tet, 0);
            assert!((q.mean_aspect_ratio - (3.0 + 2.0 * sqrt3) / 5.0).abs() < 1e-14);
            assert!((q.min_volume - h * h * h / 6.0).abs() < 1e-16);
            assert_eq!(q.min_volume_tet, 0);
            assert!((q.max_volume - h * h * h / 3.0).abs() < 1e-16);
            let smallest = mesh.min_dihedral_angles();
            assert_eq!(smallest.len(), mesh.num_tets());
            for (t, a) in (0..mesh.num_tets()).map(|t| (t, mesh.dihedral_angles(t))) {
                let want = if t % 5 == 2 { REGULAR_DEG } else { CORNER_DEG };
                let lo = a.iter().copied().fold(f64::INFINITY, f64::min);
                assert!((lo.to_degrees() - want).abs() < 1e-12, "{split:?} tet {t}: {}", lo.to_degrees());
                assert_eq!(smallest[t], lo);
            }
        }
    }

    #[test]
    fn stats_serialize_with_field_names() {
        let q = regular(1.0).quality();
        assert_eq!((q.worst_dihedral_tet, q.worst_aspect_tet, q.min_volume_tet), (0, 0, 0));
        // Edge 2√2: V = ℓ³ / (6√2) = 8/3.
        assert!((q.min_volume - 8.0 / 3.0).abs() < 1e-14);
        assert!((q.max_volume - 8.0 / 3.0).abs() < 1e-14);
        #[cfg(feature = "serde")]
        {
            let json: serde_json::Value = serde_json::to_value(q).unwrap();
            assert_eq!(json["worst_aspect_tet"], 0);
            assert!((json["min_dihedral_deg"].as_f64().unwrap() - REGULAR_DEG).abs() < 1e-12);
            assert_eq!(json.as_object().unwrap().len(), 9);
        }
    }
}
