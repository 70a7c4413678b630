//! Helpers shared by the text formats.

use crate::IoError;
use std::fmt;
use std::path::Path;

/// Refuses to write coordinates that our readers refuse to read: any beyond `limit` in
/// magnitude (`f64::MAX` for text, `f32::MAX` for binary STL's 4-byte floats), NaN
/// included. Only the positions that `used` lists are checked, where it is given.
pub(crate) fn check_writable(
    positions: &[tetfem_mesh::Vector3<f64>],
    used: Option<&mut dyn Iterator<Item = usize>>,
    limit: f64,
) -> std::io::Result<()> {
    let bad =
        |i: usize| positions.get(i).and_then(|p| p.iter().find(|c| c.is_nan() || c.abs() > limit).map(|&c| (i, c)));
    let mut found = None;
    match used {
        Some(used) => {
            for i in used {
                found = found.or_else(|| bad(i));
            }
        }
        None => found = (0..positions.len()).find_map(bad),
    }
    match found {
        Some((i, c)) => Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("vertex {i} has the coordinate {c:e}, which the file could not hold (largest {limit:e}); nothing was written"),
        )),
        None => Ok(()),
    }
}

/// Reads a whole file as UTF-8 text, naming the line of the first invalid byte.
pub(crate) fn read_text(path: &Path) -> Result<String, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        let bad = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let line = 1 + bytes[..bad].iter().filter(|&&b| b == b'\n').count();
        IoError::parse(path, line, "UTF-8 text", format!("byte 0x{:02x}", bytes[bad]))
    })
}

/// The non-blank lines of a text, with 1-based line numbers, optionally cutting `#`
/// comments, and with the line number to report when the text runs out.
pub(crate) struct DataLines<'a> {
    text: &'a str,
    lines: std::iter::Enumerate<std::str::Split<'a, char>>,
    comments: bool,
}

impl<'a> DataLines<'a> {
    pub(crate) fn new(text: &'a str, comments: bool) -> Self {
        DataLines { text, lines: text.split('\n').enumerate(), comments }
    }

    /// The line number an "ended early" error should name: the one after the last line.
    pub(crate) fn eof_line(&self) -> usize {
        self.text.lines().count() + 1
    }
}

impl<'a> Iterator for DataLines<'a> {
    type Item = (usize, &'a str);

    fn next(&mut self) -> Option<Self::Item> {
        for (n, line) in self.lines.by_ref() {
            let line = if self.comments { line.split('#').next().unwrap_or("") } else { line };
            let line = line.trim();
            if !line.is_empty() {
                return Some((n + 1, line));
            }
        }
        None
    }
}

/// A token or line quoted for an error message, shortened so that a garbage line cannot
/// flood the message.
pub(crate) fn quoted(s: &str) -> String {
    const MAX: usize = 40;
    match s.char_indices().nth(MAX) {
        Some((cut, _)) => format!("`{}…`", &s[..cut]),
        None => format!("`{s}`"),
    }
}

/// The first word of a line quoted for an error message (shortened as by [`quoted`]),
/// noting when more follows: a line of a file of another kind is not echoed whole.
pub(crate) fn first_word(line: &str) -> String {
    let mut words = line.split_whitespace();
    match (words.next(), words.next()) {
        (None, _) => "an empty line".into(),
        (Some(w), None) => quoted(w),
        (Some(w), Some(_)) => format!("{} and more on the line", quoted(w)),
    }
}

/// Formats an `f64` so that parsing the text gives back the same bits.
///
/// Plain `{}` is already round-trip exact but never uses an exponent, so `1e-300` would
/// print hundreds of digits; outside a comfortable range the shortest exponent form is used.
pub(crate) struct Exact(pub f64);

impl fmt::Display for Exact {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if a == 0.0 || !a.is_finite() || (1e-5..1e16).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

/// Parses a finite floating-point number.
pub(crate) fn finite(token: &str) -> Option<f64> {
    token.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// "1 attribute", "3 attributes".
pub(crate) fn plural(n: usize, what: &str) -> String {
    if n == 1 {
        format!("1 {what}")
    } else {
        format!("{n} {what}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_round_trips() {
        for v in [0.0, -0.0, 1.5, -2.7755575615628914e-17, 1e-300, 1e300, 0.1 + 0.2, f64::MIN_POSITIVE, 123456.789] {
            let s = Exact(v).to_string();
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{s}");
            assert!(s.len() < 30, "{s}");
        }
    }

    #[test]
    fn data_lines_number_from_one_and_skip_comments() {
        let text = "# head\n\n  a b # c\r\n#\nd\n";
        let lines: Vec<_> = DataLines::new(text, true).collect();
        assert_eq!(lines, vec![(3, "a b"), (5, "d")]);
        assert_eq!(DataLines::new(text, true).eof_line(), 6);
        assert_eq!(DataLines::new("x\ny", true).eof_line(), 3);
    }

    #[test]
    fn first_word_quotes_one_word_only() {
        assert_eq!(first_word("  solid  "), "`solid`");
        assert_eq!(first_word("This is prose"), "`This` and more on the line");
        assert_eq!(first_word(&"x".repeat(100)), format!("`{}…`", "x".repeat(40)));
        assert_eq!(first_word(" \t"), "an empty line");
    }

    #[test]
    fn quoted_shortens_on_char_boundaries() {
        assert_eq!(quoted("ab"), "`ab`");
        let long = "é".repeat(50);
        assert_eq!(quoted(&long), format!("`{}…`", "é".repeat(40)));
    }
}
