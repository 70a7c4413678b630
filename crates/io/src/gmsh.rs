//! Gmsh `.msh` files, MSH 2.2 and 4.1, ASCII and binary.

mod sections;
mod source;
mod write;

pub use write::write_gmsh41;

use crate::tagged::{error_tet, Parts, TaggedMesh, TenNodeTets};
use crate::text::plural;
use crate::IoError;
use sections::{elements_v2, elements_v4, entities, nodes_v2, nodes_v4, Data, Raw};
use source::{end_section, header, lossy_line, skip_section, Src};
use std::collections::{BTreeMap, HashSet};
use std::path::Path;

/// Reads a Gmsh `.msh` file (MSH 2.2 or 4.1, ASCII or binary); see [`parse_gmsh`].
///
/// # Errors
/// [`IoError::Io`] if the file cannot be read, otherwise as [`parse_gmsh`].
pub fn read_gmsh(path: impl AsRef<Path>) -> Result<TaggedMesh, IoError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    parse_gmsh(&bytes, path)
}

/// Parses the contents of a Gmsh `.msh` file; `path` is only used in errors.
///
/// Versions 2.2 and 4.1 are read, ASCII and binary (little- or big-endian, as the integer
/// 1 after a binary header tells), with the layouts of the Gmsh reference manual. The
/// `$MeshFormat` header must say version `2.2` or `4.1`, file type 0 or 1 and data size 8.
///
/// - 4-node tetrahedra (element type 4) make the mesh; each tet's region
///   ([`TaggedMesh::tet_regions`]) is the physical group of its volume entity, or 0 where
///   the entity is in none. An entity in several physical groups gives its tets the first,
///   with a note in [`TaggedMesh::skipped`].
/// - 10-node tetrahedra (type 11) join the mesh as 4-node tets on their corners (their
///   first four nodes), in file order among the 4-node ones; [`TaggedMesh::ten_node_tets`]
///   says how many there were and how far their edge nodes lie from the edge midpoints
///   (Gmsh's node order: corners, then edges 0-1, 1-2, 2-0, 3-0, 3-2, 3-1), and a note says
///   so. Their edge nodes are not kept.
/// - 3-node triangles (type 2), and 6-node triangles (type 9) by their corners, become
///   [`TaggedMesh::boundary`], tagged with the physical group of their surface entity: once
///   per group where there are several (as MSH 2.2 writes them), once with tag 0 where
///   there is none.
/// - Elementary entity tags are kept in [`TaggedMesh::tet_entities`] and
///   [`TaggedMesh::boundary_entities`].
/// - Points, lines, quadrangles and higher-order triangles are read past with a note such
///   as `skipped 120 line elements (type 1)`.
/// - Other volume elements (hexahedra, prisms, pyramids, tets of order 3 and up) are an
///   error: leaving them out would cut the solid.
/// - Element types Gmsh does not define (1 to 31, 92 and 93 are read) are an error too,
///   as is an element whose line does not hold its type's number of nodes.
/// - In MSH 2.2 the physical group and elementary entity are the first two tags of each
///   element. An element in several physical groups is written once per group there, so
///   repeated tets (the same four nodes) are dropped with a note, keeping the first.
/// - In MSH 4.1, `$Entities` gives the physical groups of each entity; `$Nodes` and
///   `$Elements` are read block by block. Node tags need not be contiguous.
/// - Only nodes that a kept tet or triangle uses are kept (geometry points, nodes of
///   skipped elements and orphans are dropped), in file order; [`TaggedMesh::vertex_ids`]
///   holds their node tags.
/// - `$PhysicalNames` is read past (the tags are kept, the names not); any other section
///   (`$NodeData`, `$Periodic`, `$PartitionedEntities`, …) is read past with a note.
///
/// In ASCII files every record (header, entity, node tag, coordinates, element) is one
/// line, as Gmsh writes them, and must hold exactly the numbers the format asks for. The
/// node and element totals of MSH 4.1 headers are not checked against the blocks: Gmsh
/// itself writes totals that disagree with them (4.15 counts nodes of some entities twice).
///
/// # Errors
/// [`IoError::Parse`] naming the file and line (ASCII) or [`IoError::Binary`] naming the
/// byte offset (binary, past the header) for an unsupported version, file type or data
/// size, malformed, missing or extra data, a non-finite coordinate, a repeated node tag,
/// an element naming a node that `$Nodes` does not list, an unknown element type, a volume
/// element that is not a tetrahedron, or an element with more or fewer nodes than its type
/// has;
/// [`IoError::Mesh`] (with the line of the element, in ASCII files, and its element tag)
/// if the tets do not form a valid mesh.
pub fn parse_gmsh(bytes: &[u8], path: &Path) -> Result<TaggedMesh, IoError> {
    let mut src = Src { bytes, path, pos: 0, start: 0, end: 0, order: None, last: 0 };
    let version = header(&mut src)?;
    let mut data = Data::default();
    while let Some((pos, line)) = src.line()? {
        let name = line.strip_prefix(b"$").and_then(|n| std::str::from_utf8(n).ok());
        let Some(name) = name.filter(|n| !n.is_empty() && !n.starts_with("End") && !n.contains(char::is_whitespace))
        else {
            return Err(src.error(pos, "a section such as `$Nodes`", lossy_line(line)));
        };
        let once = |present: bool| {
            if present {
                Err(src.error(pos, format!("one `${name}` section"), format!("a second `${name}`")))
            } else {
                Ok(())
            }
        };
        match (name, version) {
            ("Entities", Version::V4) => {
                once(data.entities_read)?;
                entities(&mut src, &mut data.physicals)?;
                data.entities_read = true;
            }
            ("Nodes", _) => {
                once(data.nodes.is_some())?;
                data.nodes = Some(match version {
                    Version::V2 => nodes_v2(&mut src)?,
                    Version::V4 => nodes_v4(&mut src)?,
                });
            }
            ("Elements", _) => {
                once(data.elements.is_some())?;
                data.elements = Some(match version {
                    Version::V2 => elements_v2(&mut src)?,
                    Version::V4 => elements_v4(&mut src)?,
                });
            }
            ("PhysicalNames", _) => {
                skip_section(&mut src, name)?;
            }
            _ => {
                skip_section(&mut src, name)?;
                data.skipped.push(format!("skipped section `${name}`"));
            }
        }
        end_section(&mut src, name)?;
    }
    finish(&src, version, data)
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Version {
    V2,
    V4,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Order {
    Little,
    Big,
}

/// Gmsh element types: number, nodes per element, dimension, name for messages.
const ELEMENT_TYPES: &[(i64, usize, u8, &str)] = &[
    (1, 2, 1, "line"),
    (2, 3, 2, "triangle"),
    (3, 4, 2, "quadrangle"),
    (4, 4, 3, "tetrahedron"),
    (5, 8, 3, "hexahedron"),
    (6, 6, 3, "prism"),
    (7, 5, 3, "pyramid"),
    (8, 3, 1, "3-node line"),
    (9, 6, 2, "6-node triangle"),
    (10, 9, 2, "9-node quadrangle"),
    (11, 10, 3, "10-node tetrahedron"),
    (12, 27, 3, "27-node hexahedron"),
    (13, 18, 3, "18-node prism"),
    (14, 14, 3, "14-node pyramid"),
    (15, 1, 0, "point"),
    (16, 8, 2, "8-node quadrangle"),
    (17, 20, 3, "20-node hexahedron"),
    (18, 15, 3, "15-node prism"),
    (19, 13, 3, "13-node pyramid"),
    (20, 9, 2, "9-node triangle"),
    (21, 10, 2, "10-node triangle"),
    (22, 12, 2, "12-node triangle"),
    (23, 15, 2, "15-node triangle"),
    (24, 15, 2, "15-node incomplete triangle"),
    (25, 21, 2, "21-node triangle"),
    (26, 4, 1, "4-node line"),
    (27, 5, 1, "5-node line"),
    (28, 6, 1, "6-node line"),
    (29, 20, 3, "20-node tetrahedron"),
    (30, 35, 3, "35-node tetrahedron"),
    (31, 56, 3, "56-node tetrahedron"),
    (92, 64, 3, "64-node hexahedron"),
    (93, 125, 3, "125-node hexahedron"),
];

/// Nodes per element, dimension and name of a known element type.
fn element_type(etype: i64) -> Option<(usize, u8, &'static str)> {
    ELEMENT_TYPES.iter().find(|&&(t, ..)| t == etype).map(|&(_, n, dim, name)| (n, dim, name))
}

/// The edges of Gmsh's 10-node tetrahedron: node `4 + k` lies on the edge between corners
/// `GMSH_TET10_EDGES[k]` (the Gmsh reference manual's node ordering, and the reference
/// coordinates Gmsh 4.15's `getElementProperties(11)` gives).
const GMSH_TET10_EDGES: [[usize; 2]; 6] = [[0, 1], [1, 2], [2, 0], [3, 0], [3, 2], [3, 1]];

/// Resolves tags to vertices and physical groups, drops unused nodes and builds the mesh.
fn finish(src: &Src, version: Version, data: Data) -> Result<TaggedMesh, IoError> {
    let eof = src.bytes.len();
    let nodes = data.nodes.ok_or_else(|| src.error(eof, "a `$Nodes` section", "end of file"))?;
    let elements = data.elements.ok_or_else(|| src.error(eof, "an `$Elements` section", "end of file"))?;
    let mut skipped = data.skipped;
    for (etype, count) in &elements.skipped {
        let name = element_type(*etype).map_or("unknown", |(_, _, name)| name);
        skipped.push(format!("skipped {} (type {etype})", plural(*count, &format!("{name} element"))));
    }
    let vertex = |tag: u64, element: u64, pos: usize| {
        nodes.index.get(&tag).copied().ok_or_else(|| {
            src.error(pos, "a node tag listed in `$Nodes`", format!("node {tag} (in element {element})"))
        })
    };
    let no_groups: &[i64] = &[];
    let physicals = |dim: i64, entity: i64| data.physicals.get(&(dim, entity)).map_or(no_groups, Vec::as_slice);

    // 10-node tets join the 4-node ones as their corners, in file order.
    let mixed = !elements.tets.is_empty() && !elements.tets10.is_empty();
    let mut raw_tets: Vec<(Raw<4>, Option<[u64; 6]>)> = elements.tets.into_iter().map(|r| (r, None)).collect();
    raw_tets.extend(elements.tets10.into_iter().map(|r| {
        let [a, b, c, d, edge_nodes @ ..] = r.nodes;
        let corners =
            Raw { nodes: [a, b, c, d], tag: r.tag, dim: r.dim, entity: r.entity, physical: r.physical, pos: r.pos };
        (corners, Some(edge_nodes))
    }));
    if mixed {
        raw_tets.sort_by_key(|(r, _)| r.pos);
    }
    let mut ten_node: Option<TenNodeTets> = None;
    let mut tets = Vec::with_capacity(raw_tets.len());
    let (mut tet_regions, mut tet_entities) = (Vec::new(), Vec::new());
    let (mut tet_pos, mut tet_tags) = (Vec::new(), Vec::new());
    let mut seen = HashSet::new();
    let mut repeated = 0usize;
    let mut shared = BTreeMap::new();
    for (raw, edge_nodes) in &raw_tets {
        if version == Version::V2 {
            let mut key = raw.nodes;
            key.sort_unstable();
            if !seen.insert(key) {
                repeated += 1;
                continue;
            }
        }
        let region = raw.physical.unwrap_or_else(|| {
            let groups = physicals(raw.dim, raw.entity);
            if groups.len() > 1 {
                shared.insert(raw.entity, groups);
            }
            groups.first().copied().unwrap_or(0)
        });
        let mut tet = [0; 4];
        for (v, &tag) in tet.iter_mut().zip(&raw.nodes) {
            *v = vertex(tag, raw.tag, raw.pos)?;
        }
        if let Some(edge_nodes) = edge_nodes {
            let at = |v: usize| nodes.positions[v];
            let t = ten_node.get_or_insert(TenNodeTets { count: 0, max_offset: 0.0, worst_element: raw.tag });
            t.count += 1;
            for (&tag, [a, b]) in edge_nodes.iter().zip(GMSH_TET10_EDGES) {
                let m = at(vertex(tag, raw.tag, raw.pos)?);
                let (pa, pb) = (at(tet[a]), at(tet[b]));
                // A degenerate edge is caught below as a degenerate tet; its offset means nothing.
                let length = (pb - pa).norm();
                let offset = if length > 0.0 { (m - (pa + pb) / 2.0).norm() / length } else { 0.0 };
                if offset > t.max_offset || offset.is_nan() {
                    t.max_offset = if offset.is_nan() { f64::INFINITY } else { offset };
                    t.worst_element = raw.tag;
                }
            }
        }
        tets.push(tet);
        tet_regions.push(region);
        tet_entities.push(raw.entity);
        tet_pos.push(raw.pos);
        tet_tags.push(raw.tag);
    }
    if let Some(t) = &ten_node {
        let edges = if t.is_straight_sided() {
            "their edge nodes lie at the edge midpoints".to_string()
        } else {
            format!(
                "their edges are curved: an edge node lies {:.3e} of its edge's length off the midpoint (element {})",
                t.max_offset, t.worst_element
            )
        };
        let count =
            if t.count == 1 { "1 10-node tetrahedron".into() } else { format!("{} 10-node tetrahedra", t.count) };
        skipped.push(format!("read {count} (type 11) as 4-node tets on their corners; {edges}"));
    }
    for &(node, element, pos) in &elements.edge_nodes {
        vertex(node, element, pos)?;
    }
    if elements.triangles6 > 0 {
        skipped.push(format!(
            "read {} (type 9) as 3-node triangles on their corners",
            plural(elements.triangles6, "6-node triangle")
        ));
    }
    if repeated > 0 {
        skipped.push(format!(
            "dropped {repeated} repeated {} (MSH 2.2 writes an element once per physical group; the first is kept)",
            if repeated == 1 { "tetrahedron" } else { "tetrahedra" }
        ));
    }
    for (entity, groups) in shared {
        let list: Vec<String> = groups.iter().map(i64::to_string).collect();
        skipped.push(format!(
            "volume entity {entity} is in {} physical groups ({}): its tetrahedra get the first",
            groups.len(),
            list.join(", ")
        ));
    }

    let (mut boundary, mut boundary_entities) = (Vec::new(), Vec::new());
    for raw in &elements.triangles {
        let mut face = [0; 3];
        for (v, &tag) in face.iter_mut().zip(&raw.nodes) {
            *v = vertex(tag, raw.tag, raw.pos)?;
        }
        if face[0] == face[1] || face[0] == face[2] || face[1] == face[2] {
            return Err(src.error(raw.pos, "a triangle of 3 distinct nodes", format!("element {}", raw.tag)));
        }
        let groups = match raw.physical {
            Some(p) => std::slice::from_ref(&p).to_vec(),
            None => physicals(raw.dim, raw.entity).to_vec(),
        };
        for &group in if groups.is_empty() { &[0][..] } else { &groups[..] } {
            boundary.push((face, group));
            boundary_entities.push(raw.entity);
        }
    }

    let mut parts = Parts {
        ten_node_tets: ten_node,
        positions: nodes.positions,
        vertex_ids: nodes.tags,
        vertex_refs: None,
        tets,
        tet_regions,
        tet_entities: Some(tet_entities),
        boundary,
        boundary_entities: Some(boundary_entities),
        skipped,
    };
    parts.drop_unused();
    parts.build(|source| {
        let tet = error_tet(&source);
        IoError::Mesh {
            path: src.path.to_path_buf(),
            line: tet.filter(|_| !src.binary()).and_then(|t| tet_pos.get(t)).map(|&pos| src.line_of(pos)),
            element: tet.and_then(|t| tet_tags.get(t)).and_then(|&tag| usize::try_from(tag).ok()),
            source,
        }
    })
}
