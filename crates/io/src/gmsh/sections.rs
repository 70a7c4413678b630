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
    pub(super) triangles: Vec<Raw<3>>,
    /// Count of skipped elements per type.
    pub(super) skipped: BTreeMap<i64, usize>,
}

impl Elements {
    pub(super) fn skip(&mut self, etype: i64, count: usize) {
        let n = self.skipped.entry(etype).or_default();
        *n = n.saturating_add(count);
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

/// The rest of a kept element: its `N` node tags.
pub(super) fn element_nodes<const N: usize>(src: &mut Src, v4: bool) -> Result<[u64; N], IoError> {
    let mut nodes = [0; N];
    for v in &mut nodes {
        *v = if v4 {
            src.size("a node tag")?
        } else {
            let tag = src.int("a node tag")?;
            u64::try_from(tag).map_err(|_| src.error_last("a node tag of at least 1", tag.to_string()))?
        };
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
        let cap = n.min(src.remaining() / 16);
        match etype {
            4 => {
                elements.tets.reserve(cap);
                for _ in 0..n {
                    src.record();
                    let pos = src.pos;
                    let tag = src.size("an element tag")?;
                    let nodes = element_nodes(src, true)?;
                    src.done("a tetrahedron (tag and 4 nodes)")?;
                    elements.tets.push(Raw { nodes, tag, dim, entity, physical: None, pos });
                }
            }
            2 => {
                elements.triangles.reserve(cap);
                for _ in 0..n {
                    src.record();
                    let pos = src.pos;
                    let tag = src.size("an element tag")?;
                    let nodes = element_nodes(src, true)?;
                    src.done("a triangle (tag and 3 nodes)")?;
                    elements.triangles.push(Raw { nodes, tag, dim, entity, physical: None, pos });
                }
            }
            _ => {
                elements.skip(etype, n);
                match element_type(etype) {
                    Some((per, _)) => {
                        for _ in 0..n {
                            src.record();
                            src.size("an element tag")?;
                            for _ in 0..per {
                                src.size("a node tag")?;
                            }
                            src.done(&format!("an element of type {etype} (tag and {per} nodes)"))?;
                        }
                    }
                    // An ASCII element is one line, so its node count need not be known.
                    None if !src.binary() => {
                        for _ in 0..n {
                            src.skip_record(&format!("an element of type {etype}"))?;
                        }
                    }
                    None => {
                        let expected = "an element type whose number of nodes is known";
                        return Err(src.error(type_pos, expected, etype.to_string()));
                    }
                }
            }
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
            let ntags = src.int_in("the number of tags", 0..=i64::from(i32::MAX))? as usize;
            let (physical, entity) = tags_v2(src, ntags)?;
            let dim = if etype == 4 { 3 } else { 2 };
            match etype {
                4 => {
                    let nodes = element_nodes(src, false)?;
                    elements.tets.push(Raw { nodes, tag, dim, entity, physical: Some(physical), pos });
                }
                2 => {
                    let nodes = element_nodes(src, false)?;
                    elements.triangles.push(Raw { nodes, tag, dim, entity, physical: Some(physical), pos });
                }
                _ => {
                    // An ASCII element is one line, so its node count need not be known.
                    elements.skip(etype, 1);
                    src.pos = src.end;
                }
            }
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
        let Some((per, _)) = element_type(etype) else {
            return Err(src.error(type_pos, "an element type whose number of nodes is known", etype.to_string()));
        };
        for _ in 0..follow {
            let pos = src.pos;
            let tag = src.int_in("an element tag", 0..=i64::MAX)? as u64;
            let (physical, entity) = tags_v2(src, ntags)?;
            match etype {
                4 => {
                    let nodes = element_nodes(src, false)?;
                    elements.tets.push(Raw { nodes, tag, dim: 3, entity, physical: Some(physical), pos });
                }
                2 => {
                    let nodes = element_nodes(src, false)?;
                    elements.triangles.push(Raw { nodes, tag, dim: 2, entity, physical: Some(physical), pos });
                }
                _ => {
                    for _ in 0..per {
                        src.int("a node tag")?;
                    }
                }
            }
        }
        if etype != 2 && etype != 4 {
            elements.skip(etype, follow);
        }
        read += follow;
    }
    Ok(elements)
}
