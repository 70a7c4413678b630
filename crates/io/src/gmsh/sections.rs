//! The sections of a `.msh` file: entities, nodes and elements, in MSH 2.2 and 4.1.

use super::element_type;
use super::source::Src;
use crate::IoError;
use std::collections::{BTreeMap, HashMap};
use tetfem_mesh::Vector3;

#[derive(Default)]
pub(super) struct Data {
    pub(super) entities_read: bool,
    /// Physical tags of each entity, by (dimension, entity tag), from `$Entities`.
    pub(super) physicals: HashMap<(i64, i64), Vec<i64>>,
    pub(super) nodes: Option<Nodes>,
    pub(super) elements: Option<Elements>,
    pub(super) skipped: Vec<String>,
}

pub(super) struct Nodes {
    pub(super) positions: Vec<Vector3<f64>>,
    pub(super) tags: Vec<u64>,
    pub(super) index: HashMap<u64, usize>,
}

impl Nodes {
    pub(super) fn with_capacity(n: usize) -> Self {
        Nodes { positions: Vec::with_capacity(n), tags: Vec::with_capacity(n), index: HashMap::with_capacity(n) }
    }

    /// Registers the tag of the next node.
    pub(super) fn tag(&mut self, src: &Src, tag: u64, index: usize) -> Result<(), IoError> {
        if tag == 0 {
            return Err(src.error_last("a node tag of at least 1", "0"));
        }
        if self.index.insert(tag, index).is_some() {
            return Err(src.error_last("a node tag not used before", format!("{tag} again")));
        }
        self.tags.push(tag);
        Ok(())
    }
}

/// An element as written: node tags, element tag, entity, and where it starts in the file.
pub(super) struct Raw<const N: usize> {
    pub(super) nodes: [u64; N],
    pub(super) tag: u64,
    pub(super) dim: i64,
    pub(super) entity: i64,
    /// The physical tag, in MSH 2.2; in MSH 4.1 it comes from the entity.
    pub(super) physical: Option<i64>,
    pub(super) pos: usize,
}

#[derive(Default)]
pub(super) struct Elements {
    pub(super) tets: Vec<Raw<4>>,
    /// 10-node tets, nodes in Gmsh's order: corners, then the edges 0-1, 1-2, 2-0, 3-0,
    /// 3-2, 3-1.
    pub(super) tets10: Vec<Raw<10>>,
    /// Triangles, and the corners of 6-node triangles.
    pub(super) triangles: Vec<Raw<3>>,
    /// How many of `triangles` were 6-node triangles.
    pub(super) triangles6: usize,
    /// The edge nodes of 6-node triangles, with the element's tag and start, checked
    /// against `$Nodes` like the nodes that are kept.
    pub(super) edge_nodes: Vec<(u64, u64, usize)>,
    /// Count of skipped elements per type.
    pub(super) skipped: BTreeMap<i64, usize>,
}

impl Elements {
    pub(super) fn skip(&mut self, etype: i64, count: usize) {
        let n = self.skipped.entry(etype).or_default();
        *n = n.saturating_add(count);
    }

    /// Room for `n` more elements of a kept kind.
    fn reserve(&mut self, used: Use, n: usize) {
        match used {
            Use::Tet => self.tets.reserve(n),
            Use::Tet10 => self.tets10.reserve(n),
            Use::Triangle | Use::Triangle6 => self.triangles.reserve(n),
            Use::Skip => {}
        }
    }
}

/// MSH 4.1 `$Entities`: the physical tags of every point, curve, surface and volume.
pub(super) fn entities(src: &mut Src, physicals: &mut HashMap<(i64, i64), Vec<i64>>) -> Result<(), IoError> {
    src.record();
    let mut counts = [0; 4];
    for (c, what) in counts.iter_mut().zip(["points", "curves", "surfaces", "volumes"]) {
        *c = src.count(&format!("the number of {what}"))?;
    }
    src.done("the entity counts")?;
    for (dim, &count) in counts.iter().enumerate() {
        for _ in 0..count {
            src.record();
            let tag = src.int("an entity tag")?;
            for _ in 0..if dim == 0 { 3 } else { 6 } {
                src.double("a coordinate of the entity's position or bounding box")?;
            }
            let n = src.count("the number of physical tags")?;
            let mut tags = Vec::new();
            for _ in 0..n {
                tags.push(src.int("a physical tag")?);
            }
            if dim > 0 {
                for _ in 0..src.count("the number of bounding entities")? {
                    src.int("a bounding entity tag")?;
                }
            }
            src.done("an entity")?;
            physicals.insert((dim as i64, tag), tags);
        }
    }
    Ok(())
}

/// MSH 4.1 `$Nodes`: blocks of node tags followed by their coordinates.
pub(super) fn nodes_v4(src: &mut Src) -> Result<Nodes, IoError> {
    src.record();
    let blocks = src.count("the number of node blocks")?;
    let total = src.count("the number of nodes")?;
    src.size("the smallest node tag")?;
    src.size("the largest node tag")?;
    src.done("the `$Nodes` header")?;
    // Capacity is bounded by the data so that a huge count in a short file cannot exhaust memory.
    let mut nodes = Nodes::with_capacity(total.min(src.remaining() / 32));
    for _ in 0..blocks {
        src.record();
        let dim = src.int_in("an entity dimension", 0..=3)?;
        src.int("an entity tag")?;
        let parametric = src.int_in("the parametric flag", 0..=1)?;
        let n = src.count("the number of nodes in the block")?;
        src.done("the node block header")?;
        let first = nodes.positions.len();
        for k in 0..n {
            src.record();
            let tag = src.size("a node tag")?;
            nodes.tag(src, tag, first + k)?;
            src.done("a node tag")?;
        }
        // Parametric nodes also carry u (curves and up), v (surfaces and up), w (volumes).
        let params = if parametric == 1 { dim } else { 0 };
        for _ in 0..n {
            src.record();
            let p = src.point()?;
            for _ in 0..params {
                src.double("a parametric coordinate")?;
            }
            src.done("the node's coordinates")?;
            nodes.positions.push(p);
        }
    }
    Ok(nodes)
}

/// MSH 2.2 `$Nodes`: a count, then `tag x y z` per node.
pub(super) fn nodes_v2(src: &mut Src) -> Result<Nodes, IoError> {
    let n = src.count_line("the number of nodes")?;
    let mut nodes = Nodes::with_capacity(n.min(src.remaining() / 28));
    for k in 0..n {
        src.record();
        let tag = src.int("a node tag")?;
        let tag = u64::try_from(tag).map_err(|_| src.error_last("a node tag of at least 1", tag.to_string()))?;
        nodes.tag(src, tag, k)?;
        let p = src.point()?;
        src.done("a node")?;
        nodes.positions.push(p);
    }
    Ok(nodes)
}

/// What the reader does with the elements of one type.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(super) enum Use {
    /// 4-node tetrahedra (type 4): the mesh.
    Tet,
    /// 10-node tetrahedra (type 11): their corners join the mesh.
    Tet10,
    /// 3-node triangles (type 2): the tagged boundary.
    Triangle,
    /// 6-node triangles (type 9): their corners join the tagged boundary.
    Triangle6,
    /// Points, lines, quadrangles and higher-order triangles: read past, counted in a note.
    Skip,
}

/// A known element type: its node count, its name for messages and its use.
#[derive(Clone, Copy, Debug)]
pub(super) struct Kind {
    pub(super) nodes: usize,
    pub(super) name: &'static str,
    pub(super) used: Use,
}

/// The kind of element type `etype`, read at `pos`; `element` is the element's tag where
/// the type belongs to one element (MSH 2.2 ASCII), not to a block.
///
/// Unknown types are errors, whatever the format, because their node count (and so where
/// the next element starts) is a guess; so are volume elements other than tetrahedra,
/// because leaving them out would silently cut the solid.
pub(super) fn classify(src: &Src, etype: i64, pos: usize, element: Option<u64>) -> Result<Kind, IoError> {
    let which = || match element {
        Some(tag) => format!("element {tag} of type {etype}"),
        None => format!("element type {etype}"),
    };
    let Some((nodes, dim, name)) = element_type(etype) else {
        return Err(src.error(pos, "a Gmsh element type (1 to 31, 92 or 93)", format!("{} (unknown)", which())));
    };
    let used = match etype {
        4 => Use::Tet,
        11 => Use::Tet10,
        2 => Use::Triangle,
        9 => Use::Triangle6,
        _ if dim == 3 => {
            let expected =
                "tetrahedra (element type 4 or 11) as the volume elements: tetfem meshes solids with tets only";
            return Err(src.error(pos, expected, format!("{} ({name})", which())));
        }
        _ => Use::Skip,
    };
    Ok(Kind { nodes, name, used })
}

/// What locates an element: its tag, entity and physical group, and where it starts.
#[derive(Clone, Copy)]
pub(super) struct Meta {
    pub(super) tag: u64,
    pub(super) dim: i64,
    pub(super) entity: i64,
    pub(super) physical: Option<i64>,
    pub(super) pos: usize,
}

impl Elements {
    /// Reads the node tags of an element of `kind` (type `etype`) and keeps or counts it.
    ///
    /// In ASCII files the rest of the element's line must hold exactly the type's number
    /// of node tags: a 10-node tet with four nodes is an error, not a tet.
    pub(super) fn read(&mut self, src: &mut Src, kind: Kind, etype: i64, meta: Meta, v4: bool) -> Result<(), IoError> {
        if !src.binary() {
            let left = src.words_left();
            if left != kind.nodes {
                let expected = format!("{} node tags for a {} (element type {etype})", kind.nodes, kind.name);
                return Err(src.error(meta.pos, expected, format!("{left} in element {}", meta.tag)));
            }
        }
        let Meta { tag, dim, entity, physical, pos } = meta;
        match kind.used {
            Use::Tet => {
                let nodes = element_nodes(src, v4)?;
                self.tets.push(Raw { nodes, tag, dim, entity, physical, pos });
            }
            Use::Tet10 => {
                let nodes = element_nodes(src, v4)?;
                self.tets10.push(Raw { nodes, tag, dim, entity, physical, pos });
            }
            Use::Triangle => {
                let nodes = element_nodes(src, v4)?;
                self.triangles.push(Raw { nodes, tag, dim, entity, physical, pos });
            }
            Use::Triangle6 => {
                let [a, b, c, edge_nodes @ ..]: [u64; 6] = element_nodes(src, v4)?;
                let nodes = [a, b, c];
                self.edge_nodes.extend(edge_nodes.map(|node| (node, tag, pos)));
                self.triangles.push(Raw { nodes, tag, dim, entity, physical, pos });
                self.triangles6 += 1;
            }
            Use::Skip => {
                for _ in 0..kind.nodes {
                    node_tag(src, v4)?;
                }
                self.skip(etype, 1);
            }
        }
        Ok(())
    }
}

/// A node tag: a `size_t` in MSH 4.1, an `int` of at least 1 in MSH 2.2.
fn node_tag(src: &mut Src, v4: bool) -> Result<u64, IoError> {
    if v4 {
        src.size("a node tag")
    } else {
        let tag = src.int("a node tag")?;
        u64::try_from(tag).map_err(|_| src.error_last("a node tag of at least 1", tag.to_string()))
    }
}

/// The `N` node tags of a kept element.
fn element_nodes<const N: usize>(src: &mut Src, v4: bool) -> Result<[u64; N], IoError> {
    let mut nodes = [0; N];
    for v in &mut nodes {
        *v = node_tag(src, v4)?;
    }
    Ok(nodes)
}

/// MSH 4.1 `$Elements`: blocks of elements of one type on one entity.
pub(super) fn elements_v4(src: &mut Src) -> Result<Elements, IoError> {
    src.record();
    let blocks = src.count("the number of element blocks")?;
    src.count("the number of elements")?;
    src.size("the smallest element tag")?;
    src.size("the largest element tag")?;
    src.done("the `$Elements` header")?;
    let mut elements = Elements::default();
    for _ in 0..blocks {
        src.record();
        let dim = src.int_in("an entity dimension", 0..=3)?;
        let entity = src.int("an entity tag")?;
        let etype = src.int("an element type")?;
        let type_pos = src.last;
        let n = src.count("the number of elements in the block")?;
        src.done("the element block header")?;
        let kind = classify(src, etype, type_pos, None)?;
        elements.reserve(kind.used, n.min(src.remaining() / 16));
        for _ in 0..n {
            src.record();
            let pos = src.pos;
            let tag = src.size("an element tag")?;
            elements.read(src, kind, etype, Meta { tag, dim, entity, physical: None, pos }, true)?;
            src.done(&format!("a {} (tag and {} nodes)", kind.name, kind.nodes))?;
        }
    }
    Ok(elements)
}

/// The physical and elementary tags among the `count` tags of an MSH 2.2 element.
pub(super) fn tags_v2(src: &mut Src, count: usize) -> Result<(i64, i64), IoError> {
    let (mut physical, mut entity) = (0, 0);
    for i in 0..count {
        let tag = src.int("an element tag (physical, elementary, …)")?;
        match i {
            0 => physical = tag,
            1 => entity = tag,
            _ => {}
        }
    }
    Ok((physical, entity))
}

/// The dimension of the entity an MSH 2.2 element lies on, for notes (MSH 2.2 gives the
/// physical group with each element, so the entity's dimension is never looked up).
fn dim_of(kind: Kind) -> i64 {
    match kind.used {
        Use::Tet | Use::Tet10 => 3,
        _ => 2,
    }
}

/// MSH 2.2 `$Elements`: a count, then per element `tag type ntags tags… nodes…` (ASCII),
/// or groups of elements of one type behind a header `type count ntags` (binary).
pub(super) fn elements_v2(src: &mut Src) -> Result<Elements, IoError> {
    let total = src.count_line("the number of elements")?;
    let mut elements = Elements::default();
    if !src.binary() {
        for _ in 0..total {
            src.record();
            let pos = src.pos;
            let tag = src.int_in("an element tag", 0..=i64::MAX)? as u64;
            let etype = src.int("an element type")?;
            let type_pos = src.last;
            let ntags = src.int_in("the number of tags", 0..=i64::from(i32::MAX))? as usize;
            let (physical, entity) = tags_v2(src, ntags)?;
            let kind = classify(src, etype, type_pos, Some(tag))?;
            let meta = Meta { tag, dim: dim_of(kind), entity, physical: Some(physical), pos };
            elements.read(src, kind, etype, meta, false)?;
            src.done("an element")?;
        }
        return Ok(elements);
    }
    let mut read = 0;
    while read < total {
        let etype = src.int("an element type")?;
        let type_pos = src.last;
        let follow = src.int("the number of elements that follow")?;
        let follow = usize::try_from(follow).ok().filter(|&f| f >= 1 && f <= total - read).ok_or_else(|| {
            src.error_last(format!("from 1 to {} elements (of {total} in all)", total - read), follow.to_string())
        })?;
        let ntags = src.int_in("the number of tags", 0..=i64::from(i32::MAX))? as usize;
        let kind = classify(src, etype, type_pos, None)?;
        elements.reserve(kind.used, follow.min(src.remaining() / 16));
        for _ in 0..follow {
            let pos = src.pos;
            let tag = src.int_in("an element tag", 0..=i64::MAX)? as u64;
            let (physical, entity) = tags_v2(src, ntags)?;
            let meta = Meta { tag, dim: dim_of(kind), entity, physical: Some(physical), pos };
            elements.read(src, kind, etype, meta, false)?;
        }
        read += follow;
    }
    Ok(elements)
}
