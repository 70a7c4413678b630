//! Where in a scene file a refused value is written: its line, from the TOML document's
//! spans, for messages that point at it.

use super::{Invalid, Step};

/// `problems` as one message: `origin line N: key = value: allowed` per problem, the line
/// found in `text` (the scene's TOML) where the key is written there.
pub fn located(problems: &[Invalid], origin: &str, text: Option<&str>) -> String {
    let doc = text.and_then(|t| toml::de::DeTable::parse(t).ok().map(|d| (t, d)));
    let line = |p: &Invalid| -> Option<usize> {
        let (text, doc) = doc.as_ref()?;
        let offset = span_of(doc.get_ref(), &p.path)?;
        Some(line_at(text, offset))
    };
    let one = |p: &Invalid| match line(p) {
        Some(n) => format!("line {n}: {p}"),
        None => p.to_string(),
    };
    match problems {
        [p] => match line(p) {
            Some(n) => format!("{origin} line {n}: {p}"),
            None => format!("{origin}: {p}"),
        },
        _ => {
            let mut s = format!("{origin}: {} values are not allowed:", problems.len());
            for p in problems {
                s.push_str("\n  ");
                s.push_str(&one(p));
            }
            s
        }
    }
}

/// The 1-based line of byte `offset` in `text`.
pub fn line_at(text: &str, offset: usize) -> usize {
    1 + text.as_bytes()[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count()
}

/// Where the deepest part of `path` that the document writes starts (its key, for a key).
fn span_of(doc: &toml::de::DeTable<'_>, path: &[Step]) -> Option<usize> {
    let Some(Step::Key(first)) = path.first() else { return None };
    let (key, mut value) = doc.get_key_value(first.as_str())?;
    let mut best = key.span().start;
    for step in &path[1..] {
        match step {
            Step::Key(k) => {
                // Dotted display keys (`box.spacing`) are nested tables in the document.
                for part in k.split('.') {
                    let table = value.get_ref().as_table()?;
                    let Some((key, v)) = table.get_key_value(part) else { return Some(best) };
                    best = key.span().start;
                    value = v;
                }
            }
            Step::Index(i) => {
                let Some(v) = value.get_ref().as_array().and_then(|a| a.get(*i)) else { return Some(best) };
                best = v.span().start;
                value = v;
            }
        }
    }
    Some(best)
}

/// The key path of the innermost key or value whose text holds byte `offset` (where a
/// TOML error points). A table's own span may not cover the keys under its `[header]`, so
/// the whole document is searched and the deepest match kept.
pub fn key_at(doc: &toml::de::DeTable<'_>, offset: usize) -> Vec<Step> {
    fn table(t: &toml::de::DeTable<'_>, offset: usize, path: &mut Vec<Step>, best: &mut Vec<Step>) {
        for (k, v) in t {
            path.push(Step::Key(k.get_ref().to_string()));
            if (k.span().contains(&offset) || v.span().contains(&offset)) && path.len() > best.len() {
                *best = path.clone();
            }
            value(v.get_ref(), offset, path, best);
            path.pop();
        }
    }
    fn value(v: &toml::de::DeValue<'_>, offset: usize, path: &mut Vec<Step>, best: &mut Vec<Step>) {
        if let Some(t) = v.as_table() {
            table(t, offset, path, best);
        } else if let Some(array) = v.as_array() {
            for (i, v) in array.iter().enumerate() {
                path.push(Step::Index(i));
                if v.span().contains(&offset) && path.len() > best.len() {
                    *best = path.clone();
                }
                value(v.get_ref(), offset, path, best);
                path.pop();
            }
        }
    }
    let mut best = Vec::new();
    table(doc, offset, &mut Vec::new(), &mut best);
    best
}
