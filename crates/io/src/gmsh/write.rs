//! Writing `.msh` files: ASCII MSH 4.1.

use crate::tagged::check_tags;
use crate::text::Exact;
use std::io::{self, Write};
use tetfem_mesh::TetMesh;

/// Writes `mesh` as an ASCII MSH 4.1 file that Gmsh and [`parse_gmsh`](super::parse_gmsh) read.
///
/// Each distinct value of `tet_regions` (all 0 where `None`) becomes a volume entity in
/// the physical group of that number, and each distinct tag of `boundary` (0-based
/// triangles with their tags, e.g. from [`TetMesh::boundary_faces`]) a surface entity in
/// that physical group; a tag of 0 gives an entity in no physical group, which reads back
/// as 0 (Gmsh reads such elements too, but leaves them out when it saves the mesh again
/// unless `Mesh.SaveAll` is set). Entities are numbered from 1 in increasing tag order and carry bounding boxes
/// but no boundary links. All nodes are written, with tags `1..=n` in mesh order, in one
/// block on the first volume entity; tets get element tags `1..=t` in mesh order, then
/// the triangles. Elements are written in blocks of consecutive elements with the same
/// tag, so that reading the file back gives the same order. Coordinates are written with
/// the shortest text that reads back to the same `f64`.
///
/// [`parse_gmsh`](super::parse_gmsh) drops nodes that no tet or triangle uses, so a mesh with unreferenced
/// vertices reads back renumbered. `w` should be buffered (as in
/// [`write_atomic`](crate::write_atomic)).
///
/// # Errors
/// Errors of `w`; [`io::ErrorKind::InvalidInput`] if `tet_regions` does not have one entry
/// per tet, a boundary triangle names a vertex out of range or one vertex twice, or a tag does not fit Gmsh's
/// 32-bit `int` (nothing is written then).
pub fn write_gmsh41<W: Write + ?Sized>(
    w: &mut W,
    mesh: &TetMesh,
    tet_regions: Option<&[i64]>,
    boundary: Option<&[([usize; 3], i64)]>,
) -> io::Result<()> {
    check_tags(mesh, tet_regions, boundary)?;
    let boundary = boundary.unwrap_or(&[]);
    let regions = tet_regions.map_or_else(|| vec![0; mesh.num_tets()], <[i64]>::to_vec);
    let markers: Vec<i64> = boundary.iter().map(|&(_, tag)| tag).collect();
    if let Some(tag) = regions.iter().chain(&markers).find(|&&t| i32::try_from(t).is_err()) {
        let msg = format!("tag {tag} does not fit a Gmsh physical tag (a 32-bit int)");
        return Err(io::Error::new(io::ErrorKind::InvalidInput, msg));
    }
    let distinct = |tags: &[i64]| {
        let mut d = tags.to_vec();
        d.sort_unstable();
        d.dedup();
        d
    };
    let (volume_tags, surface_tags) = (distinct(&regions), distinct(&markers));
    // Entity numbers are 1-based positions in the sorted tag lists.
    let entity = |tags: &[i64], tag: i64| tags.partition_point(|&t| t < tag) + 1;
    let vertices = mesh.vertices();
    let boxes = |tags: &[i64], elements: &mut dyn Iterator<Item = (i64, &[usize])>| {
        // Per entity `min x y z, max x y z`, as `$Entities` lists them.
        let (lo, hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut boxes = vec![[lo, lo, lo, hi, hi, hi]; tags.len()];
        for (tag, element) in elements {
            let b = &mut boxes[entity(tags, tag) - 1];
            for &v in element {
                for d in 0..3 {
                    b[d] = b[d].min(vertices[v][d]);
                    b[d + 3] = b[d + 3].max(vertices[v][d]);
                }
            }
        }
        boxes
    };
    let volume_boxes = boxes(&volume_tags, &mut regions.iter().zip(mesh.tets()).map(|(&r, t)| (r, &t[..])));
    let surface_boxes = boxes(&surface_tags, &mut boundary.iter().map(|(f, tag)| (*tag, &f[..])));

    writeln!(w, "$MeshFormat\n4.1 0 8\n$EndMeshFormat")?;
    writeln!(w, "$Entities\n0 0 {} {}", surface_tags.len(), volume_tags.len())?;
    for (tags, boxes) in [(&surface_tags, &surface_boxes), (&volume_tags, &volume_boxes)] {
        for (i, (tag, b)) in tags.iter().zip(boxes).enumerate() {
            let bbox: Vec<String> = b.iter().map(|&c| Exact(c).to_string()).collect();
            let groups = if *tag == 0 { "0".to_string() } else { format!("1 {tag}") };
            writeln!(w, "{} {} {groups} 0", i + 1, bbox.join(" "))?;
        }
    }
    writeln!(w, "$EndEntities")?;

    let n = mesh.num_vertices();
    writeln!(w, "$Nodes\n1 {n} 1 {n}\n3 1 0 {n}")?;
    for i in 1..=n {
        writeln!(w, "{i}")?;
    }
    for p in vertices {
        writeln!(w, "{} {} {}", Exact(p.x), Exact(p.y), Exact(p.z))?;
    }
    writeln!(w, "$EndNodes")?;

    let (tet_runs, triangle_runs) = (runs(&regions), runs(&markers));
    let total = mesh.num_tets() + boundary.len();
    writeln!(w, "$Elements\n{} {total} 1 {total}", tet_runs.len() + triangle_runs.len())?;
    let mut tag = 1;
    for (start, end) in tet_runs {
        writeln!(w, "3 {} 4 {}", entity(&volume_tags, regions[start]), end - start)?;
        for [a, b, c, d] in &mesh.tets()[start..end] {
            writeln!(w, "{tag} {} {} {} {}", a + 1, b + 1, c + 1, d + 1)?;
            tag += 1;
        }
    }
    for (start, end) in triangle_runs {
        writeln!(w, "2 {} 2 {}", entity(&surface_tags, markers[start]), end - start)?;
        for ([a, b, c], _) in &boundary[start..end] {
            writeln!(w, "{tag} {} {} {}", a + 1, b + 1, c + 1)?;
            tag += 1;
        }
    }
    writeln!(w, "$EndElements")
}

/// The ranges of consecutive equal values.
fn runs(values: &[i64]) -> Vec<(usize, usize)> {
    let mut runs = Vec::new();
    let mut start = 0;
    for i in 1..=values.len() {
        if i == values.len() || values[i] != values[start] {
            runs.push((start, i));
            start = i;
        }
    }
    runs
}
