//! TetGen's switches as [`TetgenOptions`].

use tetfem_mesh::MeshError;

/// The smallest radius-edge bound accepted. TetGen's refinement is only guaranteed to stop for
/// bounds of 2 and more; in practice it stops down to about 1.1 (`spot.stl` included), while 1.05 on
/// `spot.stl` showed no sign of ending.
const MIN_QUALITY: f64 = 1.1;

/// The largest radius-edge bound accepted: tritet prints the bound with 15 decimals into a 32-byte
/// buffer and fails on longer numbers.
const MAX_QUALITY: f64 = 1e12;

/// TetGen's switches that [`TetgenOptions::parse_switches`] understands, for its error messages.
const SUPPORTED: &str = "p (a surface to mesh; always implied), q[ratio] (radius-edge bound, 2.0 when no number \
     follows), a<volume> (maximum tet volume) and Q (quiet; always)";

/// How [`tetrahedralize`](crate::tetrahedralize) asks TetGen to refine the mesh.
///
/// tritet always runs TetGen's quality refinement (`-q`): with `quality: None` it uses TetGen's
/// default bound 2.0, so there is no unrefined mesh of the input vertices alone (plain `tetgen -p`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TetgenOptions {
    /// Bound on every tet's radius-edge ratio (circumradius over shortest edge), TetGen's `-q`, e.g.
    /// 1.414; `None` for TetGen's default 2.0. Accepted from 1.1 (below it TetGen may never stop) to
    /// 10¹². A regular tet has 0.61; the bound does not rule out slivers, which TetGen removes
    /// separately.
    pub quality: Option<f64>,
    /// Bound on every tet's volume, TetGen's `-a`, in the units of the surface's coordinates cubed;
    /// `None` for no bound. Must be positive, and the volume the surface encloses at most 10⁸ times
    /// this bound. TetGen's final mesh improvement may leave a few tets some percent above it.
    pub max_volume: Option<f64>,
}

impl TetgenOptions {
    /// Reads TetGen's switch syntax: `pq1.414a0.1`, `pq1.2`, `pa0.5`, `p`, with an optional leading
    /// `-` and surrounding whitespace.
    ///
    /// - `p` (the input is a surface) is always implied and may be left out;
    /// - `q` sets [`quality`](Self::quality), 2.0 (TetGen's default) when no number follows;
    /// - `a` sets [`max_volume`](Self::max_volume) and needs a number (`a0.5`, `a1e-3`);
    /// - `Q` (quiet) is accepted and changes nothing: TetGen always runs quietly here.
    ///
    /// # Errors
    /// [`MeshError::InvalidTetgenOptions`] for any other letter (the message lists the supported
    /// ones), a malformed or out-of-range number, `a` without a number, a switch given twice, or
    /// `q`'s dihedral-angle bound (`q1.4/10`), which tritet cannot pass on.
    pub fn parse_switches(switches: &str) -> Result<Self, MeshError> {
        let trimmed = switches.trim();
        let body = trimmed.strip_prefix('-').unwrap_or(trimmed);
        let mut options = TetgenOptions::default();
        let (mut seen_q, mut seen_a) = (false, false);
        let mut rest = body;
        while let Some(letter) = rest.chars().next() {
            rest = &rest[letter.len_utf8()..];
            match letter {
                'p' | 'Q' => {}
                'q' | 'a' => {
                    let seen = if letter == 'q' { &mut seen_q } else { &mut seen_a };
                    if std::mem::replace(seen, true) {
                        return Err(bad_options(format!("`{letter}` is given twice in `{switches}`")));
                    }
                    let (number, after) = split_number(rest);
                    rest = after;
                    let value = if number.is_empty() {
                        None
                    } else {
                        Some(number.parse::<f64>().map_err(|_| {
                            bad_options(format!("`{letter}{number}` in `{switches}`: `{number}` is not a number"))
                        })?)
                    };
                    if letter == 'q' {
                        if rest.starts_with(['/', ',']) {
                            return Err(bad_options(format!(
                                "`{switches}`: q's second number (a minimum dihedral angle) is not supported; \
                                 tritet passes TetGen only the radius-edge bound, as in `q1.414`"
                            )));
                        }
                        options.quality = Some(value.unwrap_or(2.0));
                    } else {
                        let value = value.ok_or_else(|| {
                            bad_options(format!("`a` in `{switches}` needs a maximum tet volume, as in `a0.1`"))
                        })?;
                        options.max_volume = Some(value);
                    }
                }
                other => {
                    return Err(bad_options(format!(
                        "unknown switch `{other}` in `{switches}`; supported are {SUPPORTED}"
                    )))
                }
            }
        }
        options.check()?;
        Ok(options)
    }

    /// Checks the fields' ranges, which the public fields let callers set to anything.
    pub(crate) fn check(&self) -> Result<(), MeshError> {
        if let Some(q) = self.quality {
            if !(MIN_QUALITY..=MAX_QUALITY).contains(&q) {
                return Err(bad_options(format!(
                    "the radius-edge bound q must be between {MIN_QUALITY} and {MAX_QUALITY:e}, got {q} \
                     (below {MIN_QUALITY} TetGen's refinement may never stop)"
                )));
            }
        }
        if let Some(a) = self.max_volume {
            if !(a.is_finite() && a > 0.0) {
                return Err(bad_options(format!("the maximum tet volume a must be positive and finite, got {a}")));
            }
        }
        Ok(())
    }
}

pub(crate) fn bad_options(reason: String) -> MeshError {
    MeshError::InvalidTetgenOptions { reason }
}

/// Splits a leading number (digits and `.`, then an exponent such as `e-3` if digits follow it) off `s`.
fn split_number(s: &str) -> (&str, &str) {
    let bytes = s.as_bytes();
    let mut end = bytes.iter().take_while(|b| b.is_ascii_digit() || **b == b'.').count();
    if end > 0 && matches!(bytes.get(end), Some(b'e' | b'E')) {
        let sign = usize::from(matches!(bytes.get(end + 1), Some(b'+' | b'-')));
        let digits = bytes[(end + 1 + sign).min(bytes.len())..].iter().take_while(|b| b.is_ascii_digit()).count();
        if digits > 0 {
            end += 1 + sign + digits;
        }
    }
    s.split_at(end)
}
