//! The bytes of a `.msh` file: ASCII records and binary values, with their positions for errors.

use super::{Order, Version};
use crate::text::{first_word, quoted};
use crate::IoError;
use std::path::Path;
use tetfem_mesh::Vector3;

/// A `.msh` file being read: a position in its bytes, and the byte order once the header
/// has said the data are binary.
pub(super) struct Src<'a> {
    pub(super) bytes: &'a [u8],
    pub(super) path: &'a Path,
    pub(super) pos: usize,
    /// Start and end (the line break or the end of the data) of the current ASCII record.
    pub(super) start: usize,
    pub(super) end: usize,
    pub(super) order: Option<Order>,
    /// Start of the last value read, for errors about what it means.
    pub(super) last: usize,
}

impl<'a> Src<'a> {
    pub(super) fn binary(&self) -> bool {
        self.order.is_some()
    }

    /// An error at byte `pos`: with its line in ASCII files, its offset in binary ones
    /// (where line numbers mean nothing past the header).
    pub(super) fn error(&self, pos: usize, expected: impl Into<String>, found: impl Into<String>) -> IoError {
        if self.binary() {
            IoError::Binary {
                path: self.path.to_path_buf(),
                offset: pos as u64,
                expected: expected.into(),
                found: found.into(),
            }
        } else {
            IoError::parse(self.path, self.line_of(pos), expected, found)
        }
    }

    pub(super) fn error_last(&self, expected: impl Into<String>, found: impl Into<String>) -> IoError {
        self.error(self.last, expected, found)
    }

    /// The 1-based line of byte `pos`; one past the last line at the end of the data.
    pub(super) fn line_of(&self, pos: usize) -> usize {
        let before = &self.bytes[..pos.min(self.bytes.len())];
        let line = 1 + before.iter().filter(|&&b| b == b'\n').count();
        let unterminated = self.bytes.last().is_some_and(|&b| b != b'\n');
        if pos >= self.bytes.len() && unterminated {
            line + 1
        } else {
            line
        }
    }

    pub(super) fn skip_whitespace(&mut self, limit: usize) {
        while self.pos < limit && self.bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    /// The next non-blank line, trimmed, with its start, consuming its line break; `None`
    /// at the end of the data. Section markers and MSH 2.2 counts are such lines, also in
    /// binary files.
    pub(super) fn line(&mut self) -> Result<Option<(usize, &'a [u8])>, IoError> {
        self.skip_whitespace(self.bytes.len());
        if self.pos == self.bytes.len() {
            return Ok(None);
        }
        let start = self.pos;
        let end = self.bytes[start..].iter().position(|&b| b == b'\n').map_or(self.bytes.len(), |i| start + i);
        self.pos = (end + 1).min(self.bytes.len());
        Ok(Some((start, self.bytes[start..end].trim_ascii())))
    }

    /// A count alone on a line, as MSH 2.2 writes before its nodes and elements.
    pub(super) fn count_line(&mut self, what: &str) -> Result<usize, IoError> {
        match self.line()? {
            Some((pos, line)) => std::str::from_utf8(line)
                .ok()
                .and_then(|t| t.parse().ok())
                .ok_or_else(|| self.error(pos, what, lossy_line(line))),
            None => Err(self.error(self.bytes.len(), what, "end of file")),
        }
    }

    /// Starts the next record: in ASCII, the next non-blank line.
    pub(super) fn record(&mut self) {
        if self.binary() {
            return;
        }
        self.skip_whitespace(self.bytes.len());
        self.start = self.pos;
        self.end = self.bytes[self.pos..].iter().position(|&b| b == b'\n').map_or(self.bytes.len(), |i| self.pos + i);
    }

    /// Checks that the current ASCII record holds nothing more.
    pub(super) fn done(&mut self, what: &str) -> Result<(), IoError> {
        if self.binary() {
            return Ok(());
        }
        self.skip_whitespace(self.end);
        if self.pos < self.end {
            let rest = &self.bytes[self.pos..self.end];
            let word = rest.split(|b| b.is_ascii_whitespace()).next().unwrap_or(rest);
            return Err(self.error(self.pos, format!("the end of the line after {what}"), lossy(word)));
        }
        Ok(())
    }

    /// Number of words left in the current ASCII record.
    pub(super) fn words_left(&self) -> usize {
        let rest = &self.bytes[self.pos.min(self.end)..self.end];
        rest.split(|b| b.is_ascii_whitespace()).filter(|w| !w.is_empty()).count()
    }

    /// The next word of the current ASCII record.
    pub(super) fn token(&mut self, what: &str) -> Result<&'a str, IoError> {
        self.skip_whitespace(self.end);
        if self.pos >= self.end {
            let found = if self.end >= self.bytes.len() { "end of file" } else { "end of line" };
            // A record cut by the end of the data is reported on its own line.
            let at = if self.pos > self.start { self.start } else { self.pos };
            return Err(self.error(at, what, found));
        }
        let start = self.pos;
        while self.pos < self.end && !self.bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        self.last = start;
        let word = &self.bytes[start..self.pos];
        std::str::from_utf8(word).map_err(|_| self.error(start, what, lossy(word)))
    }

    /// The next `N` bytes of binary data.
    pub(super) fn take<const N: usize>(&mut self, what: &str) -> Result<[u8; N], IoError> {
        self.last = self.pos;
        let Some(bytes) = self.bytes.get(self.pos..).and_then(|rest| rest.get(..N)) else {
            let found = format!("end of file ({} bytes left)", self.bytes.len().saturating_sub(self.pos));
            return Err(self.error(self.pos, format!("{what} ({N} bytes)"), found));
        };
        let mut out = [0; N];
        out.copy_from_slice(bytes);
        self.pos += N;
        Ok(out)
    }

    pub(super) fn parsed<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, IoError> {
        let word = self.token(what)?;
        word.parse().map_err(|_| self.error_last(what, quoted(word)))
    }

    /// An `int` of the format: 32 bits in ASCII files too, so that what is read can be
    /// written again (and as Gmsh itself reads it).
    pub(super) fn int(&mut self, what: &str) -> Result<i64, IoError> {
        match self.order {
            Some(Order::Little) => Ok(i32::from_le_bytes(self.take(what)?).into()),
            Some(Order::Big) => Ok(i32::from_be_bytes(self.take(what)?).into()),
            None => {
                let v: i64 = self.parsed(what)?;
                i32::try_from(v)
                    .map(i64::from)
                    .map_err(|_| self.error_last(format!("{what} (a 32-bit integer)"), v.to_string()))
            }
        }
    }

    /// A `size_t` of the format (8 bytes in binary files, data size 8).
    pub(super) fn size(&mut self, what: &str) -> Result<u64, IoError> {
        match self.order {
            Some(Order::Little) => Ok(u64::from_le_bytes(self.take(what)?)),
            Some(Order::Big) => Ok(u64::from_be_bytes(self.take(what)?)),
            None => self.parsed(what),
        }
    }

    pub(super) fn double(&mut self, what: &str) -> Result<f64, IoError> {
        match self.order {
            Some(Order::Little) => Ok(f64::from_le_bytes(self.take(what)?)),
            Some(Order::Big) => Ok(f64::from_be_bytes(self.take(what)?)),
            None => self.parsed(what),
        }
    }

    /// A `size_t` count that must fit in memory indices.
    pub(super) fn count(&mut self, what: &str) -> Result<usize, IoError> {
        let n = self.size(what)?;
        usize::try_from(n).map_err(|_| self.error_last(what, n.to_string()))
    }

    /// An `int` that must lie in `range`.
    pub(super) fn int_in(&mut self, what: &str, range: std::ops::RangeInclusive<i64>) -> Result<i64, IoError> {
        let v = self.int(what)?;
        if range.contains(&v) {
            Ok(v)
        } else {
            Err(self.error_last(format!("{what} from {} to {}", range.start(), range.end()), v.to_string()))
        }
    }

    pub(super) fn point(&mut self) -> Result<Vector3<f64>, IoError> {
        let mut xyz = [0.0; 3];
        for c in &mut xyz {
            *c = self.double("a node coordinate")?;
            if !c.is_finite() {
                return Err(self.error_last("a finite node coordinate", c.to_string()));
            }
        }
        Ok(Vector3::from(xyz))
    }

    pub(super) fn remaining(&self) -> usize {
        self.bytes.len().saturating_sub(self.pos)
    }
}

/// Bytes quoted for a message.
pub(super) fn lossy(bytes: &[u8]) -> String {
    quoted(&String::from_utf8_lossy(bytes))
}

/// The first word of a line quoted for a message, not the whole line.
pub(super) fn lossy_line(line: &[u8]) -> String {
    first_word(&String::from_utf8_lossy(line))
}

/// Reads `$MeshFormat … $EndMeshFormat` and, for binary files, the byte order.
pub(super) fn header(src: &mut Src) -> Result<Version, IoError> {
    let expected = "`$MeshFormat` (the start of a Gmsh .msh file)";
    match src.line()? {
        Some((_, b"$MeshFormat")) => {}
        Some((pos, line)) => return Err(src.error(pos, expected, lossy_line(line))),
        None => return Err(src.error(src.bytes.len(), expected, "end of file")),
    }
    src.record();
    let word = src.token("the MSH version")?;
    let version = match word {
        "2.2" => Version::V2,
        "4.1" => Version::V4,
        _ => return Err(src.error_last("MSH version 2.2 or 4.1", quoted(word))),
    };
    let file_type = src.int_in("the file type", 0..=1)?;
    let data_size = src.int("the data size")?;
    if data_size != 8 {
        return Err(src.error_last("data size 8 (the size of a double and of a size_t)", data_size.to_string()));
    }
    src.done("the version, file type and data size")?;
    if file_type == 1 {
        // A binary int 1 follows the header line, by which readers tell the byte order.
        src.pos = (src.end + 1).min(src.bytes.len());
        src.order = Some(Order::Little);
        let one = src.take::<4>("the integer 1 that gives the byte order")?;
        src.order = match one {
            _ if one == 1i32.to_le_bytes() => Some(Order::Little),
            _ if one == 1i32.to_be_bytes() => Some(Order::Big),
            _ => {
                let found = format!("bytes {:02x} {:02x} {:02x} {:02x}", one[0], one[1], one[2], one[3]);
                return Err(src.error_last("the integer 1 that gives the byte order", found));
            }
        };
    }
    end_section(src, "MeshFormat")?;
    Ok(version)
}

pub(super) fn end_section(src: &mut Src, name: &str) -> Result<(), IoError> {
    let expected = format!("`$End{name}`");
    match src.line()? {
        Some((_, line)) if line.strip_prefix(b"$End") == Some(name.as_bytes()) => Ok(()),
        Some((pos, line)) => Err(src.error(pos, expected, lossy_line(line))),
        None => Err(src.error(src.bytes.len(), expected, "end of file")),
    }
}

/// Moves to the `$End<name>` line that closes a section which is not read.
pub(super) fn skip_section(src: &mut Src, name: &str) -> Result<(), IoError> {
    let marker = format!("$End{name}");
    let marker = marker.as_bytes();
    let start = src.pos;
    let at_line_start = |i: usize| i == start || src.bytes[i - 1] == b'\n';
    let found = src.bytes[start..].windows(marker.len()).enumerate().find_map(|(k, w)| {
        let i = start + k;
        (w == marker && at_line_start(i)).then_some(i)
    });
    match found {
        Some(i) => {
            src.pos = i;
            Ok(())
        }
        None => Err(src.error(src.bytes.len(), format!("`$End{name}`"), "end of file")),
    }
}
