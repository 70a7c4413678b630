//! Gmsh `.msh` files, MSH 2.2 and 4.1, ASCII and binary.

mod sections;
mod source;
mod write;

pub use write::write_gmsh41;

use crate::tagged::{error_tet, Parts, TaggedMesh};
use crate::text::plural;
use crate::IoError;
use sections::{elements_v2, elements_v4, entities, nodes_v2, nodes_v4, Data};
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
/// - 3-node triangles (type 2) become [`TaggedMesh::boundary`], tagged with the physical
///   group of their surface entity: once per group where there are several (as MSH 2.2
///   writes them), once with tag 0 where there is none.
/// - Elementary entity tags are kept in [`TaggedMesh::tet_entities`] and
///   [`TaggedMesh::boundary_entities`].
/// - Other element types (points, lines, quadrangles, second-order elements, …) are read
///   past with a note such as `skipped 120 line elements (type 1)`.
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
/// an element naming a node that `$Nodes` does not list, or a binary block of an element
/// type whose node count is unknown;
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

/// Gmsh element types: number, nodes per element, name for notes.
const ELEMENT_TYPES: &[(i64, usize, &str)] = &[
    (1, 2, "line"),
    (2, 3, "triangle"),
    (3, 4, "quadrangle"),
    (4, 4, "tetrahedron"),
    (5, 8, "hexahedron"),
    (6, 6, "prism"),
    (7, 5, "pyramid"),
    (8, 3, "3-node line"),
    (9, 6, "6-node triangle"),
    (10, 9, "9-node quadrangle"),
    (11, 10, "10-node tetrahedron"),
    (12, 27, "27-node hexahedron"),
    (13, 18, "18-node prism"),
    (14, 14, "14-node pyramid"),
    (15, 1, "point"),
    (16, 8, "8-node quadrangle"),
    (17, 20, "20-node hexahedron"),
    (18, 15, "15-node prism"),
    (19, 13, "13-node pyramid"),
    (20, 9, "9-node triangle"),
    (21, 10, "10-node triangle"),
    (22, 12, "12-node triangle"),
    (23, 15, "15-node triangle"),
    (24, 15, "15-node incomplete triangle"),
    (25, 21, "21-node triangle"),
    (26, 4, "4-node line"),
    (27, 5, "5-node line"),
    (28, 6, "6-node line"),
    (29, 20, "20-node tetrahedron"),
    (30, 35, "35-node tetrahedron"),
    (31, 56, "56-node tetrahedron"),
    (92, 64, "64-node hexahedron"),
    (93, 125, "125-node hexahedron"),
];

fn element_type(etype: i64) -> Option<(usize, &'static str)> {
    ELEMENT_TYPES.iter().find(|&&(t, _, _)| t == etype).map(|&(_, n, name)| (n, name))
}

/// Resolves tags to vertices and physical groups, drops unused nodes and builds the mesh.
fn finish(src: &Src, version: Version, data: Data) -> Result<TaggedMesh, IoError> {
    let eof = src.bytes.len();
    let nodes = data.nodes.ok_or_else(|| src.error(eof, "a `$Nodes` section", "end of file"))?;
    let elements = data.elements.ok_or_else(|| src.error(eof, "an `$Elements` section", "end of file"))?;
    let mut skipped = data.skipped;
    for (etype, count) in &elements.skipped {
        let name = element_type(*etype).map_or("unknown", |(_, name)| name);
        skipped.push(format!("skipped {} (type {etype})", plural(*count, &format!("{name} element"))));
    }
    let vertex = |tag: u64, element: u64, pos: usize| {
        nodes.index.get(&tag).copied().ok_or_else(|| {
            src.error(pos, "a node tag listed in `$Nodes`", format!("node {tag} (in element {element})"))
        })
    };
    let no_groups: &[i64] = &[];
    let physicals = |dim: i64, entity: i64| data.physicals.get(&(dim, entity)).map_or(no_groups, Vec::as_slice);

    let mut tets = Vec::with_capacity(elements.tets.len());
    let (mut tet_regions, mut tet_entities) = (Vec::new(), Vec::new());
    let (mut tet_pos, mut tet_tags) = (Vec::new(), Vec::new());
    let mut seen = HashSet::new();
    let mut repeated = 0usize;
    let mut shared = BTreeMap::new();
    for raw in &elements.tets {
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
        tets.push(tet);
        tet_regions.push(region);
        tet_entities.push(raw.entity);
        tet_pos.push(raw.pos);
        tet_tags.push(raw.tag);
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
