//! Named selections of a scene resolved on the mesh: as nodes, boundary faces or
//! elements, from the mesh's shapes, TetGen markers and regions, node lists, the
//! boundary's normals, and combinations of other selections.

use crate::model::MeshData;
use crate::scene::{FaceNormalSpec, Scene, SelectionSpec, SideSpec};
use anyhow::{bail, Context, Result};
use nalgebra::Vector3;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use tetfem_mesh::{QuadraticNodes, Region, Side, TetMesh};

/// A selection resolved on demand as nodes, faces or elements.
pub struct Selections<'a> {
    scene: &'a Scene,
    data: &'a MeshData,
    base: PathBuf,
}

impl<'a> Selections<'a> {
    pub fn new(scene: &'a Scene, data: &'a MeshData, base: &Path) -> Self {
        Selections { scene, data, base: base.to_path_buf() }
    }

    fn spec(&self, name: &str, user: &str) -> Result<&'a SelectionSpec> {
        self.scene.selection.get(name).with_context(|| {
            let known: Vec<&String> = self.scene.selection.keys().collect();
            format!("{user} refers to selection \"{name}\", which is not defined; defined: {known:?}")
        })
    }

    fn region(&self, name: &str, spec: &SelectionSpec) -> Result<Option<Region>> {
        let v = |a: [f64; 3]| Vector3::from(a);
        Ok(Some(if let Some(side) = spec.side {
            Region::Side(match side {
                SideSpec::XMin => Side::XMin,
                SideSpec::XMax => Side::XMax,
                SideSpec::YMin => Side::YMin,
                SideSpec::YMax => Side::YMax,
                SideSpec::ZMin => Side::ZMin,
                SideSpec::ZMax => Side::ZMax,
            })
        } else if let Some(b) = &spec.aabb {
            Region::Box { min: v(b.min), max: v(b.max) }
        } else if let Some(b) = &spec.relative_box {
            Region::RelativeBox { min: v(b.min), max: v(b.max) }
        } else if let Some(p) = &spec.plane {
            Region::Plane { point: v(p.point), normal: v(p.normal), tolerance: p.tolerance }
        } else if let Some(h) = &spec.half_space {
            Region::HalfSpace { point: v(h.point), normal: v(h.normal) }
        } else if let Some(s) = &spec.sphere {
            Region::Sphere { center: v(s.center), radius: s.radius }
        } else if let Some(n) = &spec.nodes {
            Region::Nodes(n.clone())
        } else if let Some(file) = &spec.nodes_file {
            Region::Nodes(read_node_list(&self.base.join(file), name, self.data.mesh.num_vertices())?)
        } else if spec.all == Some(true) {
            Region::All
        } else if spec.all == Some(false) {
            bail!("[selection.{name}]: `all = false` selects nothing; remove the selection or use `all = true`");
        } else {
            return Ok(None);
        }))
    }

    fn nonempty<T>(&self, name: &str, what: &str, user: &str, items: Vec<T>) -> Result<Vec<T>> {
        if items.is_empty() {
            bail!(
                "selection \"{name}\" (used by {user}) matched no {what}; the mesh spans {}",
                describe_bbox(&self.data.mesh)
            );
        }
        Ok(items)
    }

    /// The selections `spec` is built from (`all_of`, `any_of`, `not`), or the faces it
    /// picks by their normal; `None` for a shape the mesh selects itself.
    fn derived<'s>(&self, spec: &'s SelectionSpec) -> Option<Derived<'s>> {
        if let Some(names) = &spec.all_of {
            Some(Derived::AllOf(names))
        } else if let Some(names) = &spec.any_of {
            Some(Derived::AnyOf(names))
        } else if let Some(name) = &spec.not {
            Some(Derived::Not(name))
        } else {
            spec.face_normal.as_ref().map(Derived::FaceNormal)
        }
    }

    /// The boundary faces (oriented outward, in the mesh's order) whose rest normal is
    /// within the angle of the direction.
    fn facing_faces(&self, f: &FaceNormalSpec) -> Vec<[usize; 3]> {
        let direction = Vector3::from(f.direction).normalize();
        let cos = f.angle.to_radians().cos();
        let v = self.data.mesh.vertices();
        self.data
            .mesh
            .boundary_faces()
            .into_iter()
            .filter(|t| {
                let n = (v[t[1]] - v[t[0]]).cross(&(v[t[2]] - v[t[0]]));
                let norm = n.norm();
                norm > 0.0 && n.dot(&direction) >= cos * norm
            })
            .collect()
    }

    /// Selected nodes (sorted).
    pub fn nodes(&self, name: &str, user: &str) -> Result<Vec<usize>> {
        let spec = self.spec(name, user)?;
        if let Some(derived) = self.derived(spec) {
            let all = self.data.mesh.num_vertices();
            let nodes = match derived {
                Derived::FaceNormal(f) => sorted_unique(self.facing_faces(f).into_iter().flatten()),
                d => d.combine(all, |n| self.nodes(n, &format!("[selection.{name}]")))?,
            };
            return self.nonempty(name, "node", user, nodes);
        }
        let nodes = match self.region(name, spec)? {
            Some(region) => self.data.mesh.select_nodes(&region).with_context(|| format!("[selection.{name}]"))?,
            None => {
                let m = spec.marker;
                let r = spec.region;
                if let Some(m) = m {
                    let mut set = BTreeSet::new();
                    if let Some(markers) = &self.data.node_markers {
                        set.extend(markers.iter().enumerate().filter(|(_, &k)| k == m).map(|(v, _)| v));
                    }
                    if let Some(faces) = &self.data.face_markers {
                        set.extend(faces.iter().filter(|(_, k)| *k == m).flat_map(|(f, _)| *f));
                    }
                    if self.data.node_markers.is_none() && self.data.face_markers.is_none() {
                        bail!("[selection.{name}]: `marker` needs a TetGen mesh with boundary markers; this mesh has none");
                    }
                    set.into_iter().collect()
                } else if let Some(r) = r {
                    let tets = self.region_tets(name, r)?;
                    let set: BTreeSet<usize> = tets.iter().flat_map(|&t| self.data.mesh.tets()[t]).collect();
                    set.into_iter().collect()
                } else {
                    unreachable!("Scene::parse checks one shape key")
                }
            }
        };
        self.nonempty(name, "node", user, nodes)
    }

    /// The nodes a fix holds: [`nodes`](Self::nodes) for 4-node tets; for 10-node tets
    /// also the edge nodes, by position for geometric shapes and by both ends selected for
    /// index-based ones (`nodes`, `nodes_file`, `marker`, `region`).
    pub fn dof_nodes(&self, name: &str, user: &str, quadratic: Option<&QuadraticNodes>) -> Result<Vec<usize>> {
        let vertices = self.nodes(name, user)?;
        let Some(q) = quadratic else { return Ok(vertices) };
        let spec = self.spec(name, user)?;
        if let Some(derived) = self.derived(spec) {
            let nodes = match derived {
                Derived::FaceNormal(f) => sorted_unique(
                    self.facing_faces(f).into_iter().flat_map(|t| q.face_nodes(t).expect("a boundary face's nodes")),
                ),
                d => d.combine(q.num_nodes(), |n| self.dof_nodes(n, &format!("[selection.{name}]"), quadratic))?,
            };
            return self.nonempty(name, "node", user, nodes);
        }
        match self.region(name, spec)? {
            Some(Region::Nodes(_)) | None => Ok(q.extend_selection(&vertices)),
            Some(region) => {
                self.data.mesh.select_quadratic_nodes(q, &region).with_context(|| format!("[selection.{name}]"))
            }
        }
    }

    /// Selected boundary faces, oriented outward.
    pub fn faces(&self, name: &str, user: &str) -> Result<Vec<[usize; 3]>> {
        let spec = self.spec(name, user)?;
        if let Some(derived) = self.derived(spec) {
            let faces = match derived {
                Derived::FaceNormal(f) => self.facing_faces(f),
                d => {
                    // Combined by index into the boundary's face list, which keeps each
                    // face's outward orientation.
                    let boundary = self.data.boundary_faces();
                    let key = |f: &[usize; 3]| {
                        let mut k = *f;
                        k.sort_unstable();
                        k
                    };
                    let index: std::collections::HashMap<[usize; 3], usize> =
                        boundary.iter().enumerate().map(|(i, f)| (key(f), i)).collect();
                    let picked = d.combine(boundary.len(), |n| {
                        Ok(sorted_unique(self.faces(n, &format!("[selection.{name}]"))?.iter().map(|f| index[&key(f)])))
                    })?;
                    picked.into_iter().map(|i| boundary[i]).collect()
                }
            };
            return self.nonempty(name, "boundary face", user, faces);
        }
        let faces = match self.region(name, spec)? {
            Some(region) => {
                self.data.mesh.select_boundary_faces(&region).with_context(|| format!("[selection.{name}]"))?
            }
            None => {
                if let Some(m) = spec.marker {
                    let Some(marked) = &self.data.face_markers else {
                        bail!("[selection.{name}]: faces by `marker` need the TetGen .face file next to the mesh");
                    };
                    let wanted: BTreeSet<[usize; 3]> = marked
                        .iter()
                        .filter(|(_, k)| *k == m)
                        .map(|(f, _)| {
                            let mut s = *f;
                            s.sort_unstable();
                            s
                        })
                        .collect();
                    self.data
                        .mesh
                        .boundary_faces()
                        .into_iter()
                        .filter(|f| {
                            let mut s = *f;
                            s.sort_unstable();
                            wanted.contains(&s)
                        })
                        .collect()
                } else {
                    let nodes: BTreeSet<usize> = self.nodes(name, user)?.into_iter().collect();
                    self.data
                        .mesh
                        .boundary_faces()
                        .into_iter()
                        .filter(|f| f.iter().all(|v| nodes.contains(v)))
                        .collect()
                }
            }
        };
        self.nonempty(name, "boundary face", user, faces)
    }

    /// Selected elements.
    pub fn elements(&self, name: &str, user: &str) -> Result<Vec<usize>> {
        let spec = self.spec(name, user)?;
        if let Some(derived) = self.derived(spec) {
            let tets = match derived {
                Derived::FaceNormal(f) => {
                    let faces: BTreeSet<[usize; 3]> = self
                        .facing_faces(f)
                        .into_iter()
                        .map(|mut t| {
                            t.sort_unstable();
                            t
                        })
                        .collect();
                    (0..self.data.mesh.num_tets())
                        .filter(|&e| {
                            let t = self.data.mesh.tets()[e];
                            [[t[0], t[1], t[2]], [t[0], t[1], t[3]], [t[0], t[2], t[3]], [t[1], t[2], t[3]]].iter().any(
                                |f| {
                                    let mut k = *f;
                                    k.sort_unstable();
                                    faces.contains(&k)
                                },
                            )
                        })
                        .collect()
                }
                d => d.combine(self.data.mesh.num_tets(), |n| self.elements(n, &format!("[selection.{name}]")))?,
            };
            return self.nonempty(name, "element", user, tets);
        }
        let tets = match self.region(name, spec)? {
            Some(region) => self.data.mesh.select_tets(&region).with_context(|| format!("[selection.{name}]"))?,
            None => {
                if let Some(r) = spec.region {
                    self.region_tets(name, r)?
                } else {
                    bail!("[selection.{name}]: a `marker` selects nodes and boundary faces, not elements; use `region`")
                }
            }
        };
        self.nonempty(name, "element", user, tets)
    }

    fn region_tets(&self, name: &str, r: f64) -> Result<Vec<usize>> {
        let Some(regions) = &self.data.regions else {
            bail!("[selection.{name}]: `region` needs a TetGen mesh with region attributes; this mesh has none");
        };
        Ok(regions.iter().enumerate().filter(|(_, &a)| a == r).map(|(t, _)| t).collect())
    }
}

/// A selection computed from others or from the boundary's normals.
enum Derived<'s> {
    AllOf(&'s [String]),
    AnyOf(&'s [String]),
    Not(&'s str),
    FaceNormal(&'s FaceNormalSpec),
}

impl Derived<'_> {
    /// The intersection, union or complement (within `0..universe`) of the sorted index
    /// lists `of(name)` gives for the named selections.
    fn combine(&self, universe: usize, of: impl Fn(&str) -> Result<Vec<usize>>) -> Result<Vec<usize>> {
        Ok(match self {
            Derived::AllOf(names) => {
                let mut sets = names.iter().map(|n| of(n));
                let first: BTreeSet<usize> = sets.next().transpose()?.unwrap_or_default().into_iter().collect();
                sets.try_fold(first, |acc, next| {
                    let next: BTreeSet<usize> = next?.into_iter().collect();
                    Ok::<_, anyhow::Error>(acc.intersection(&next).copied().collect())
                })?
                .into_iter()
                .collect()
            }
            Derived::AnyOf(names) => {
                let mut all = BTreeSet::new();
                for n in names.iter() {
                    all.extend(of(n)?);
                }
                all.into_iter().collect()
            }
            Derived::Not(name) => {
                let held: BTreeSet<usize> = of(name)?.into_iter().collect();
                (0..universe).filter(|i| !held.contains(i)).collect()
            }
            Derived::FaceNormal(_) => unreachable!("face_normal is not combined from other selections"),
        })
    }
}

fn sorted_unique(items: impl IntoIterator<Item = usize>) -> Vec<usize> {
    let set: BTreeSet<usize> = items.into_iter().collect();
    set.into_iter().collect()
}

fn describe_bbox(mesh: &TetMesh) -> String {
    let (lo, hi) = mesh.bounding_box();
    format!("({:.4}, {:.4}, {:.4}) to ({:.4}, {:.4}, {:.4}) m", lo.x, lo.y, lo.z, hi.x, hi.y, hi.z)
}

/// The node indices of a `nodes_file`, each checked against the mesh's `vertices`; a word
/// that is not one is quoted alone (shortened), with its line, so a file of another kind
/// does not flood the message.
fn read_node_list(path: &Path, name: &str, vertices: usize) -> Result<Vec<usize>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("[selection.{name}] nodes_file = \"{}\"", path.display()))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("");
        for word in line.split(|c: char| c.is_whitespace() || c == ',') {
            if word.is_empty() {
                continue;
            }
            let Ok(n) = word.parse::<usize>() else {
                bail!(
                    "{} line {}: [selection.{name}] nodes_file: expected a node index (an integer from 0 to {}), \
                     found {}",
                    path.display(),
                    i + 1,
                    vertices.saturating_sub(1),
                    shortened(word)
                );
            };
            if n >= vertices {
                bail!(
                    "{} line {}: [selection.{name}] nodes_file: node {n} is out of range: the mesh has {vertices} \
                     vertices, numbered from 0 to {}",
                    path.display(),
                    i + 1,
                    vertices.saturating_sub(1)
                );
            }
            out.push(n);
        }
    }
    Ok(out)
}

/// A word of a file quoted for a message, cut to 40 characters.
fn shortened(word: &str) -> String {
    match word.char_indices().nth(40) {
        Some((cut, _)) => format!("`{}…`", &word[..cut]),
        None => format!("`{word}`"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3×3×3-vertex unit box (spacing 0.5) with the given selections, and a load that
    /// uses `probe` so the scene is complete.
    fn model(selections: &str) -> (Scene, MeshData) {
        let text = format!(
            "[mesh]\nbox = {{ vertices = [3, 3, 3], spacing = 0.5 }}\n{selections}\n[selection.bottom]\nside = \
             \"z_min\"\n[[material]]\nmodel = \"linear\"\nyoungs = 1e6\npoisson = 0.3\n[[fix]]\nselection = \
             \"bottom\"\n[[load]]\nselection = \"bottom\"\ntraction = [0, 0, 1]\n"
        );
        let scene = Scene::parse(&text, "scene.toml").unwrap();
        let data = crate::model::build_mesh(&scene, Path::new("")).unwrap();
        (scene, data)
    }

    #[test]
    fn combined_selections_intersect_unite_and_complement() {
        let (scene, data) = model(
            "[selection.left]\nside = \"x_min\"\n[selection.front]\nside = \"y_min\"\n[selection.edge]\nall_of = \
             [\"left\", \"front\"]\n[selection.either]\nany_of = [\"left\", \"front\"]\n[selection.inside]\nnot = \
             \"either\"\n[selection.left_half]\nhalf_space = { point = [0.5, 0, 0], normal = [1, 0, 0] }\n\
             [selection.front_half]\nhalf_space = { point = [0, 0.5, 0], normal = [0, 1, 0] }\n\
             [selection.quarter]\nall_of = [\"left_half\", \"front_half\"]\n",
        );
        let sel = Selections::new(&scene, &data, Path::new(""));
        let v = data.mesh.vertices();
        let edge = sel.nodes("edge", "test").unwrap();
        assert_eq!(edge.len(), 3);
        assert!(edge.iter().all(|&n| v[n].x == 0.0 && v[n].y == 0.0));
        let either = sel.nodes("either", "test").unwrap();
        assert_eq!(either.len(), 9 + 9 - 3);
        let inside = sel.nodes("inside", "test").unwrap();
        assert_eq!(inside.len(), 27 - 15);
        assert!(inside.iter().all(|&n| v[n].x > 0.0 && v[n].y > 0.0));
        // Faces: the two sides' faces together, none in common (they meet at an edge).
        assert_eq!(sel.faces("either", "test").unwrap().len(), 8 + 8);
        assert!(sel.faces("edge", "test").unwrap_err().to_string().contains("matched no boundary face"));
        // Elements, combined by element: the quarter of the box on the −x and −y side.
        let quarter = sel.elements("quarter", "test").unwrap();
        let left: BTreeSet<usize> = sel.elements("left_half", "test").unwrap().into_iter().collect();
        let front: BTreeSet<usize> = sel.elements("front_half", "test").unwrap().into_iter().collect();
        assert_eq!(quarter, left.intersection(&front).copied().collect::<Vec<_>>());
        assert!(!quarter.is_empty() && quarter.len() < left.len());
    }

    #[test]
    fn face_normal_picks_the_faces_facing_a_direction() {
        let (scene, data) = model(
            "[selection.top]\nface_normal = { direction = [0, 0, 2], angle = 10 }\n[selection.sides]\nface_normal = \
             { direction = [1, 0, 0], angle = 91 }\n",
        );
        let sel = Selections::new(&scene, &data, Path::new(""));
        let v = data.mesh.vertices();
        let top = sel.faces("top", "test").unwrap();
        assert_eq!(top.len(), 8);
        assert!(top.iter().flatten().all(|&n| v[n].z == 1.0));
        assert_eq!(sel.nodes("top", "test").unwrap().len(), 9);
        // Within 91° of +x: the +x side and the four sides at 90°, not the −x side.
        let sides = sel.faces("sides", "test").unwrap();
        assert_eq!(sides.len(), 8 * 5);
        assert!(!sides.iter().any(|f| f.iter().all(|&n| v[n].x == 0.0)));
        // The elements under the top: each owns a top face.
        let under = sel.elements("top", "test").unwrap();
        assert_eq!(under.len(), 8);
    }

    #[test]
    fn a_selection_that_refers_back_to_itself_is_refused() {
        let text = "[mesh]\nbox = { vertices = [3, 3, 3], spacing = 0.5 }\n[selection.a]\nall_of = [\"b\"]\n\
                    [selection.b]\nnot = \"a\"\n[selection.c]\nany_of = [\"nope\"]\n[[material]]\nmodel = \
                    \"linear\"\nyoungs = 1e6\npoisson = 0.3\n[[fix]]\nselection = \"a\"\n[[load]]\nselection = \
                    \"a\"\ntraction = [0, 0, 1]\n";
        let err = Scene::parse(text, "scene.toml").unwrap_err().to_string();
        assert!(err.contains("refers back to itself through \"a\" → \"b\" → \"a\""), "{err}");
        assert!(err.contains("[selection.c] any_of[0] = \"nope\"") || err.contains("\"nope\""), "{err}");
    }
}
