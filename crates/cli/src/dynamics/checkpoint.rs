//! Checkpoints of a motion: everything a run needs to continue from a step bit for bit (the
//! motion's state, the energy and probe tables, the series written so far), in a
//! `checkpoint/` folder of the output folder.
//!
//! The file `state.bin` starts with a header — a magic, the format version and a hash of
//! the scene and mesh — and then the state in bincode; it is written atomically after the
//! VTU files it lists have been linked beside it, so a run killed at any instant leaves
//! either the previous checkpoint or the new one, whole. `tetfem run --resume` refuses a
//! checkpoint of another scene, mesh, tetfem version or format.

use super::EnergyRow;
use crate::model::MeshData;
use crate::scene::Scene;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tetfem_solve::MotionState;

/// The file's first bytes.
const MAGIC: &[u8; 16] = b"tetfem motion ck";
/// The layout of [`Checkpoint`]; raised whenever it changes.
pub const FORMAT: u32 = 1;
/// The checkpoint file in its folder.
const FILE: &str = "state.bin";

/// A motion at one step, and what the run has recorded up to it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The tetfem version that wrote it.
    pub tetfem_version: String,
    /// The last step done.
    pub step: usize,
    /// The motion's state after it.
    pub state: MotionState,
    /// The energy table, from step 0.
    pub rows: Vec<EnergyRow>,
    /// The probe's mean displacement per step.
    pub probe_rows: Vec<(f64, [f64; 3])>,
    /// The VTU files written, with their times.
    pub series: Vec<(f64, String)>,
}

/// Where one analysis keeps its checkpoint, and the hash it must carry.
#[derive(Debug, Clone)]
pub struct Checkpoints {
    /// `checkpoint/` (or `checkpoint/<analysis>/`) in the output folder.
    pub dir: PathBuf,
    /// Of the scene and mesh (see [`scene_hash`]).
    pub hash: u64,
    /// Continue from the checkpoint there (`--resume`).
    pub resume: bool,
}

/// FNV-1a, 64 bits: stable across platforms and Rust versions (std's hasher is not).
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
}

/// A hash of what determines a motion: the scene as read (without where it writes and how
/// often it checkpoints), the mesh's vertices (their bits) and tets, and the tetfem
/// version.
pub fn scene_hash(scene: &Scene, data: &MeshData) -> u64 {
    let mut s = scene.clone();
    s.output.directory = PathBuf::new();
    if let Some(d) = &mut s.dynamics {
        d.checkpoint_every = None;
    }
    let mut h = Fnv::new();
    h.write(env!("CARGO_PKG_VERSION").as_bytes());
    h.write(serde_json::to_string(&s).unwrap_or_default().as_bytes());
    for v in data.mesh.vertices() {
        for c in [v.x, v.y, v.z] {
            h.write(&c.to_bits().to_le_bytes());
        }
    }
    for t in data.mesh.tets() {
        for &v in t {
            h.write(&(v as u64).to_le_bytes());
        }
    }
    h.0
}

impl Checkpoints {
    /// Writes `checkpoint`, whose series files must already be in the folder
    /// ([`keep_file`](Self::keep_file)).
    pub fn save(&self, checkpoint: &Checkpoint) -> Result<()> {
        std::fs::create_dir_all(&self.dir).with_context(|| format!("creating {}", self.dir.display()))?;
        let payload = bincode::serde::encode_to_vec(checkpoint, bincode::config::standard())
            .context("encoding the checkpoint")?;
        let path = self.dir.join(FILE);
        tetfem_io::write_atomic(&path, |w| {
            w.write_all(MAGIC)?;
            w.write_all(&FORMAT.to_le_bytes())?;
            w.write_all(&self.hash.to_le_bytes())?;
            w.write_all(&payload)
        })
        .with_context(|| format!("writing the checkpoint {}", path.display()))?;
        Ok(())
    }

    /// The step of the checkpoint in the folder, if there is a readable one.
    pub fn peek_step(&self) -> Option<usize> {
        self.load().ok().flatten().map(|c| c.step)
    }

    /// The checkpoint in the folder (`None` if there is none).
    ///
    /// # Errors
    /// A file that is not a checkpoint, of another format, or of another scene or mesh.
    pub fn load(&self) -> Result<Option<Checkpoint>> {
        let path = self.dir.join(FILE);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e).with_context(|| format!("reading the checkpoint {}", path.display())),
        };
        let header = MAGIC.len() + 4 + 8;
        if bytes.len() < header || &bytes[..MAGIC.len()] != MAGIC {
            bail!("{} is not a tetfem checkpoint", path.display());
        }
        let format = u32::from_le_bytes(bytes[16..20].try_into().expect("4 bytes"));
        if format != FORMAT {
            bail!(
                "{} is a checkpoint of format {format}, this tetfem reads format {FORMAT}: run the scene again without \
                 --resume",
                path.display()
            );
        }
        let hash = u64::from_le_bytes(bytes[20..28].try_into().expect("8 bytes"));
        if hash != self.hash {
            bail!(
                "{} was written for another scene, mesh or tetfem version (hash {hash:016x}, this run's is {:016x}): \
                 resuming would continue a different motion; run without --resume to start over",
                path.display(),
                self.hash
            );
        }
        let (checkpoint, _): (Checkpoint, usize) =
            bincode::serde::decode_from_slice(&bytes[header..], bincode::config::standard())
                .with_context(|| format!("decoding the checkpoint {}", path.display()))?;
        Ok(Some(checkpoint))
    }

    /// Keeps a copy of the series file `name` of `from` in the checkpoint folder (a hard
    /// link where the file system has them).
    pub fn keep_file(&self, from: &Path, name: &str) -> Result<()> {
        std::fs::create_dir_all(&self.dir).with_context(|| format!("creating {}", self.dir.display()))?;
        link_or_copy(&from.join(name), &self.dir.join(name))
    }

    /// Puts the checkpoint's series file `name` into `to`.
    pub fn restore_file(&self, to: &Path, name: &str) -> Result<()> {
        link_or_copy(&self.dir.join(name), &to.join(name))
    }

    /// Removes the folder once the run's results are in place.
    pub fn remove(&self) -> Result<()> {
        match std::fs::remove_dir_all(&self.dir) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                Err(e).with_context(|| format!("removing the checkpoint {}", self.dir.display()))
            }
            _ => Ok(()),
        }
    }
}

fn link_or_copy(from: &Path, to: &Path) -> Result<()> {
    let _ = std::fs::remove_file(to);
    if std::fs::hard_link(from, to).is_err() {
        std::fs::copy(from, to).with_context(|| format!("copying {} to {}", from.display(), to.display()))?;
    }
    Ok(())
}
