//! Triangle surfaces for the tests of several modules.

use nalgebra::Vector3;
use std::collections::HashMap;

/// Vertices and triangles.
pub(crate) type Surface = (Vec<Vector3<f64>>, Vec<[usize; 3]>);

/// The unit cube `[0, 1]³`, outward, two triangles per face.
pub(crate) fn cube() -> Surface {
    let vertices = (0..8).map(|v| Vector3::new((v & 1) as f64, ((v >> 1) & 1) as f64, (v >> 2) as f64)).collect();
    let triangles = vec![
        [0, 2, 3],
        [0, 3, 1],
        [4, 5, 7],
        [4, 7, 6],
        [0, 1, 5],
        [0, 5, 4],
        [2, 6, 7],
        [2, 7, 3],
        [0, 4, 6],
        [0, 6, 2],
        [1, 3, 7],
        [1, 7, 5],
    ];
    (vertices, triangles)
}

/// The unit sphere as an icosahedron subdivided `levels` times (20·4^levels triangles).
pub(crate) fn icosphere(levels: usize) -> Surface {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut vertices: Vec<Vector3<f64>> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Vector3::from(*p).normalize())
    .collect();
    let mut triangles = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut midpoint = HashMap::new();
        let mut split = |a: usize, b: usize, vertices: &mut Vec<Vector3<f64>>| {
            *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                vertices.push(((vertices[a] + vertices[b]) / 2.0).normalize());
                vertices.len() - 1
            })
        };
        let mut finer = Vec::with_capacity(4 * triangles.len());
        for [a, b, c] in triangles {
            let (ab, bc, ca) = (split(a, b, &mut vertices), split(b, c, &mut vertices), split(c, a, &mut vertices));
            finer.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = finer;
    }
    (vertices, triangles)
}

/// The cube `origin + [0, size]³`, outward, triangulated as [`cube`].
pub(crate) fn cube_at(origin: [f64; 3], size: f64) -> Surface {
    let (v, t) = cube();
    (v.iter().map(|p| Vector3::from(origin) + p * size).collect(), t)
}

/// Both surfaces in one, the second's vertices numbered after the first's.
pub(crate) fn union((mut v, mut t): Surface, (v2, t2): Surface) -> Surface {
    let n = v.len();
    v.extend(v2);
    t.extend(t2.iter().map(|f| f.map(|i| i + n)));
    (v, t)
}

/// A xorshift generator in [0, 1), so the tests need no dependency.
pub(crate) fn random(state: &mut u64) -> f64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    (*state >> 11) as f64 / (1u64 << 53) as f64
}
