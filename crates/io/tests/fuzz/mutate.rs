//! Mutations of valid files: byte edits, line edits, token replacements by values that
//! readers must refuse or survive (huge and negative counts, NaN, infinities, overflowing
//! integers, keywords out of place) and overwritten binary words. Depends only on `std`,
//! proptest and [`super::rng`], since tetfem-cli's scene fuzz tests include it too.

use proptest::prelude::*;

/// Words put in place of a token, or inserted.
const TOKENS: &[&str] = &[
    "0",
    "1",
    "-1",
    "2",
    "3",
    "4",
    "10",
    "11",
    "15",
    "24",
    "999",
    "1000000000",
    "2147483647",
    "2147483648",
    "-2147483648",
    "-2147483649",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "9223372036854775808",
    "18446744073709551615",
    "18446744073709551616",
    "99999999999999999999999999",
    "1000000000 4 0",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e309",
    "1e-320",
    "-0",
    "0.5",
    "1.5",
    "1e999",
    "0x10",
    "",
    "#",
    "$EndNodes",
    "$Nodes",
    "$Elements",
    "$EndElements",
    "$Entities",
    "End",
    "Vertices",
    "Tetrahedra",
    "Triangles",
    "solid",
    "endsolid",
    "facet normal 0 0 0",
    "vertex",
    "<",
    ">",
    "</DataArray>",
    "<DataArray type=\"Float64\">",
    "<Piece NumberOfPoints=\"1000000000\" NumberOfCells=\"1000000000\">",
    "&amp;",
    "&#0;",
    "&#x110000;",
    "<!--",
    "]]>",
    "\u{e9}",
    "\u{feff}",
    "\r",
    "\t",
];

/// Binary words written over the data: counts, tags and types a reader must check.
const WORDS: &[u64] = &[
    0,
    1,
    2,
    3,
    4,
    11,
    15,
    999,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
    0x1_0000_0000,
    1 << 62,
    u64::MAX,
    0x7ff8_0000_0000_0000, // f64 NaN
    0x7ff0_0000_0000_0000, // f64 infinity
    0x7fef_ffff_ffff_ffff, // f64::MAX
    1,                     // the smallest subnormal f64, as bits
    0x8000_0000_0000_0000, // -0.0
    0x7fc0_0000,           // f32 NaN
    0x7f80_0000,           // f32 infinity
];

/// One edit; positions are taken modulo the length of the data when applied.
#[derive(Debug, Clone)]
pub enum Mutation {
    /// Cuts the data at a position.
    Truncate(usize),
    /// Overwrites one byte.
    SetByte(usize, u8),
    /// Flips one bit of a byte.
    FlipBit(usize, u8),
    /// Inserts bytes.
    Insert(usize, Vec<u8>),
    /// Deletes up to the given number of bytes.
    Delete(usize, usize),
    /// Repeats a line.
    DuplicateLine(usize),
    /// Removes a line.
    DeleteLine(usize),
    /// Exchanges two lines.
    SwapLines(usize, usize),
    /// Puts a word of [`TOKENS`] in place of a whitespace-separated token.
    ReplaceToken(usize, &'static str),
    /// Replaces the `k`-th numeric token by a number near it or anywhere in range (from the
    /// seed): such files are often still valid, so the checks of accepted input run.
    Number(usize, u64),
    /// Inserts a word of [`TOKENS`] before a token.
    InsertToken(usize, &'static str),
    /// Overwrites `width` (4 or 8) bytes with a word, little- or big-endian.
    Word(usize, usize, u64, bool),
}

fn token() -> impl Strategy<Value = &'static str> {
    prop::sample::select(TOKENS)
}

/// One mutation, token and line edits weighted most since they reach furthest into a parser.
pub fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        1 => any::<usize>().prop_map(Mutation::Truncate),
        2 => (any::<usize>(), any::<u8>()).prop_map(|(at, b)| Mutation::SetByte(at, b)),
        2 => (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Mutation::FlipBit(at, bit)),
        1 => (any::<usize>(), prop::collection::vec(any::<u8>(), 1..4)).prop_map(|(at, b)| Mutation::Insert(at, b)),
        1 => (any::<usize>(), 1usize..16).prop_map(|(at, n)| Mutation::Delete(at, n)),
        2 => any::<usize>().prop_map(Mutation::DuplicateLine),
        2 => any::<usize>().prop_map(Mutation::DeleteLine),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        6 => (any::<usize>(), token()).prop_map(|(at, t)| Mutation::ReplaceToken(at, t)),
        2 => (any::<usize>(), token()).prop_map(|(at, t)| Mutation::InsertToken(at, t)),
        6 => (any::<usize>(), any::<u64>()).prop_map(|(at, seed)| Mutation::Number(at, seed)),
        3 => (any::<usize>(), prop_oneof![Just(4usize), Just(8usize)], prop::sample::select(WORDS), any::<bool>())
            .prop_map(|(at, width, word, big)| Mutation::Word(at, width, word, big)),
    ]
}

/// One to `max` mutations; half the cases get a single one, which a reader more often
/// accepts, so that the checks of accepted input run often too.
pub fn mutations(max: usize) -> impl Strategy<Value = Vec<Mutation>> {
    prop_oneof![prop::collection::vec(mutation(), 1..=1), prop::collection::vec(mutation(), 1..=max)]
}

/// Byte ranges of the lines (without their line breaks).
fn lines(data: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, &b) in data.iter().enumerate() {
        if b == b'\n' {
            out.push((start, i));
            start = i + 1;
        }
    }
    if start < data.len() {
        out.push((start, data.len()));
    }
    out
}

/// Byte ranges of the whitespace-separated tokens.
fn tokens(data: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, &b) in data.iter().enumerate() {
        match (b.is_ascii_whitespace(), start) {
            (false, None) => start = Some(i),
            (true, Some(s)) => {
                out.push((s, i));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, data.len()));
    }
    out
}

/// A number in place of `old` (a numeric token): a neighbour, a sign change, zero, or any
/// finite `f64`, chosen by `seed`.
fn replacement(old: &str, seed: u64) -> String {
    let mut rng = super::rng::Rng::new(seed);
    if let Ok(i) = old.parse::<i64>() {
        return match rng.below(4) {
            0 => i.wrapping_add(1).to_string(),
            1 => i.wrapping_sub(1).to_string(),
            2 => i.wrapping_add(rng.below(10) as i64).to_string(),
            _ => (rng.below(3) as i64 - 1).to_string(),
        };
    }
    let v: f64 = old.parse().unwrap_or(0.0);
    let new = match rng.below(5) {
        0 => -v,
        1 => v * (1.0 + 1e-15),
        2 => v + rng.unit(),
        3 => 0.0,
        _ => rng.any_finite(),
    };
    format!("{new:e}")
}

/// `data` with `mutations` applied in order.
pub fn apply(data: &[u8], mutations: &[Mutation]) -> Vec<u8> {
    let mut d = data.to_vec();
    for m in mutations {
        let len = d.len();
        match *m {
            Mutation::Truncate(at) => d.truncate(at % (len + 1)),
            Mutation::SetByte(at, b) if len > 0 => d[at % len] = b,
            Mutation::FlipBit(at, bit) if len > 0 => d[at % len] ^= 1 << bit,
            Mutation::Insert(at, ref bytes) => {
                let at = at % (len + 1);
                d.splice(at..at, bytes.iter().copied());
            }
            Mutation::Delete(at, n) if len > 0 => {
                let at = at % len;
                d.drain(at..(at + n).min(len));
            }
            Mutation::DuplicateLine(k) => {
                let l = lines(&d);
                if !l.is_empty() {
                    let (s, e) = l[k % l.len()];
                    let mut copy = d[s..e].to_vec();
                    copy.push(b'\n');
                    d.splice(s..s, copy);
                }
            }
            Mutation::DeleteLine(k) => {
                let l = lines(&d);
                if !l.is_empty() {
                    let (s, e) = l[k % l.len()];
                    d.drain(s..(e + 1).min(len));
                }
            }
            Mutation::SwapLines(a, b) => {
                let l = lines(&d);
                if !l.is_empty() {
                    let (a, b) = (l[a % l.len()], l[b % l.len()]);
                    let (first, second) = if a.0 <= b.0 { (a, b) } else { (b, a) };
                    if first != second {
                        let mut out = d[..first.0].to_vec();
                        out.extend_from_slice(&d[second.0..second.1]);
                        out.extend_from_slice(&d[first.1..second.0]);
                        out.extend_from_slice(&d[first.0..first.1]);
                        out.extend_from_slice(&d[second.1..]);
                        d = out;
                    }
                }
            }
            Mutation::ReplaceToken(k, t) => {
                let l = tokens(&d);
                if !l.is_empty() {
                    let (s, e) = l[k % l.len()];
                    d.splice(s..e, t.bytes());
                }
            }
            Mutation::Number(k, seed) => {
                let numeric: Vec<(usize, usize)> = tokens(&d)
                    .into_iter()
                    .filter(|&(s, e)| std::str::from_utf8(&d[s..e]).is_ok_and(|t| t.parse::<f64>().is_ok()))
                    .collect();
                if !numeric.is_empty() {
                    let (s, e) = numeric[k % numeric.len()];
                    let new = replacement(std::str::from_utf8(&d[s..e]).unwrap_or("0"), seed);
                    d.splice(s..e, new.into_bytes());
                }
            }
            Mutation::InsertToken(k, t) => {
                let l = tokens(&d);
                let at = if l.is_empty() { 0 } else { l[k % l.len()].0 };
                let mut word = t.as_bytes().to_vec();
                word.push(b' ');
                d.splice(at..at, word);
            }
            Mutation::Word(at, width, word, big) if len >= width => {
                let at = at % (len - width + 1);
                let bytes = if big { word.to_be_bytes() } else { word.to_le_bytes() };
                let bytes = if width == 4 {
                    let b = if big { &bytes[4..] } else { &bytes[..4] };
                    b.to_vec()
                } else {
                    bytes.to_vec()
                };
                d[at..at + width].copy_from_slice(&bytes);
            }
            _ => {}
        }
    }
    d
}
