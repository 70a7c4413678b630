//! The XML of a `.vtu` file, parsed by roxmltree into an arena of elements that know their
//! lines, and roxmltree's errors turned into messages that name the line and what was
//! expected there.

use crate::text::{first_word, quoted};
use crate::IoError;
use std::borrow::Cow;
use std::collections::HashMap;
use std::path::Path;

/// An element of the document, in an arena so that walking a deeply nested input does not
/// recurse.
pub(super) struct Element<'a> {
    pub(super) name: &'a str,
    /// Line of the start tag.
    pub(super) line: usize,
    attributes: Vec<(&'a str, &'a str)>,
    pub(super) children: Vec<usize>,
    /// The element's own character data, piece by piece with the line each starts on.
    pub(super) text: Vec<(usize, &'a str)>,
}

impl Element<'_> {
    pub(super) fn attribute(&self, name: &str) -> Option<&str> {
        self.attributes.iter().find(|(n, _)| *n == name).map(|(_, v)| *v)
    }

    pub(super) fn tag(&self) -> String {
        match self.attribute("Name") {
            Some(name) => quoted(&format!("<{} Name=\"{name}\">", self.name)),
            None => format!("`<{}>`", self.name),
        }
    }

    /// The whitespace-separated words of the element's text, each with its line.
    pub(super) fn words(&self) -> impl Iterator<Item = (usize, &str)> + '_ {
        self.text.iter().flat_map(|&(line, text)| {
            text.split('\n').enumerate().flat_map(move |(i, l)| l.split_ascii_whitespace().map(move |w| (line + i, w)))
        })
    }
}

/// Byte offsets of line starts, to turn offsets into 1-based line numbers.
struct LineIndex(Vec<usize>);

impl LineIndex {
    fn new(text: &str) -> Self {
        LineIndex(std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect())
    }

    fn line(&self, offset: usize) -> usize {
        self.0.partition_point(|&start| start <= offset)
    }
}

/// The text of a document as roxmltree is given it, with what its messages need.
pub(super) struct Source<'t> {
    /// The file's text without a byte order mark and with the contents of `<AppendedData>`
    /// (raw binary, not XML) left out but for their line breaks.
    text: Cow<'t, str>,
    path: &'t Path,
    lines: LineIndex,
    /// The line messages about the end of the file name.
    eof_line: usize,
}

impl<'t> Source<'t> {
    pub(super) fn new(text: &'t str, path: &'t Path) -> Result<Self, IoError> {
        let eof_line = text.lines().count() + 1;
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut source = Source { text: Cow::Borrowed(text), path, lines: LineIndex::new(text), eof_line };
        // Only the end tag of appended data matters: any array using it is refused for its format.
        if let Some(start) = text.find("<AppendedData") {
            let Some(close) = text[start..].find('>').map(|i| start + i) else {
                return Err(source.error(eof_line, "`>` closing `<AppendedData`", "end of file"));
            };
            if !text[..close].ends_with('/') {
                let Some(end) = text[close..].rfind("</AppendedData").map(|i| close + i) else {
                    return Err(source.error(eof_line, "`</AppendedData>`", "end of file"));
                };
                let breaks = "\n".repeat(text[close + 1..end].matches('\n').count());
                source.text = Cow::Owned(format!("{}{breaks}{}", &text[..close + 1], &text[end..]));
                source.lines = LineIndex::new(&source.text);
            }
        }
        Ok(source)
    }

    fn error(&self, line: usize, expected: impl Into<String>, found: impl Into<String>) -> IoError {
        IoError::parse(self.path, line, expected, found)
    }

    /// Parses the text as XML.
    ///
    /// # Errors
    /// [`IoError::Parse`] for text that is not well-formed XML, or that has a document type.
    pub(super) fn parse(&self) -> Result<roxmltree::Document<'_>, IoError> {
        // roxmltree recurses once per level of nesting, so a deep enough document would overflow
        // the stack: it never sees one deeper than any `.vtu` is.
        if let Some(at) = too_deep(&self.text) {
            let expected = format!("at most {MAX_DEPTH} levels of nested elements");
            return Err(self.error(self.lines.line(at), expected, self.found(at)));
        }
        let tree = roxmltree::Document::parse(&self.text).map_err(|e| self.xml_error(&e))?;
        // roxmltree reads a character reference beyond Unicode (`&#x110000;`) as U+FFFD, where
        // XML makes it an error.
        for node in tree.root_element().descendants() {
            let raw = node.attributes().map(|a| a.range_value()).chain(node.is_text().then(|| node.range()));
            for range in raw {
                if let Some(amp) = self.text.get(range.clone()).and_then(beyond_unicode) {
                    let at = range.start + amp;
                    return Err(self.error(self.lines.line(at), REFERENCE, self.found(at)));
                }
            }
        }
        Ok(tree)
    }

    /// The elements of `tree` in document order, the root first.
    pub(super) fn elements<'d>(&self, tree: &'d roxmltree::Document<'_>) -> Vec<Element<'d>> {
        let mut elements: Vec<Element<'d>> = Vec::new();
        let mut index: HashMap<roxmltree::NodeId, usize> = HashMap::new();
        for node in tree.root_element().descendants() {
            let line = self.lines.line(node.range().start);
            let parent = node.parent().and_then(|p| index.get(&p.id()).copied());
            if node.is_element() {
                let attributes = node.attributes().map(|a| (a.name(), a.value())).collect();
                let id = elements.len();
                let name = node.tag_name().name();
                elements.push(Element { name, line, attributes, children: Vec::new(), text: Vec::new() });
                index.insert(node.id(), id);
                if let Some(parent) = parent {
                    elements[parent].children.push(id);
                }
            } else if let (true, Some(text), Some(parent)) = (node.is_text(), node.text(), parent) {
                elements[parent].text.push((line, text));
            }
        }
        elements
    }

    /// The byte offset of roxmltree's 1-based row and (character) column.
    fn offset(&self, pos: roxmltree::TextPos) -> usize {
        let text = &self.text;
        let row = (pos.row as usize).max(1);
        let Some(&start) = self.lines.0.get(row - 1) else { return text.len() };
        let end = self.lines.0.get(row).copied().unwrap_or(text.len());
        let line = &text[start..end];
        start + line.char_indices().nth((pos.col as usize).max(1) - 1).map_or(line.len(), |(i, _)| i)
    }

    /// What the text holds at `at`, for messages.
    fn found(&self, at: usize) -> String {
        match self.text.get(at..).and_then(|rest| rest.split('\n').next()).map(str::trim_end) {
            Some(rest) if !rest.trim().is_empty() => first_word(rest),
            Some(_) if at < self.text.len() => "a line break".into(),
            _ => "end of file".into(),
        }
    }

    /// The offset and name of the first start tag.
    fn root(&self) -> Option<(usize, &str)> {
        let text: &str = &self.text;
        let mut from = 0;
        while let Some(i) = text[from..].find('<') {
            let lt = from + i;
            let rest = &text[lt..];
            let skip = [("<?", "?>"), ("<!--", "-->"), ("<!", ">")].iter().find(|(open, _)| rest.starts_with(open));
            match skip {
                Some((_, close)) => from = lt + rest.find(close)? + close.len(),
                None => return Some((lt, name_at(text, lt + 1))),
            }
        }
        None
    }

    /// The line of the last start tag `<name` before `before`, or of `before` itself.
    fn start_line(&self, name: &str, before: usize) -> usize {
        let text = &self.text[..before];
        let mut end = text.len();
        while let Some(i) = text[..end].rfind('<') {
            if name_at(text, i + 1) == name {
                return self.lines.line(i);
            }
            end = i;
        }
        self.lines.line(before)
    }

    /// The first comment, CDATA section or declaration that opens at or before `at` (anywhere
    /// with `anywhere`) and never closes: what closes it and where it opened.
    fn unclosed(&self, at: usize, anywhere: bool) -> Option<String> {
        let text: &str = &self.text;
        [("<!--", "-->", "the comment"), ("<![CDATA[", "]]>", "the CDATA section"), ("<?", "?>", "the declaration")]
            .iter()
            .find_map(|&(open, close, what)| {
                let mut from = 0;
                while let Some(i) = text[from..].find(open) {
                    let start = from + i;
                    if start > at && !anywhere {
                        return None;
                    }
                    match text[start + open.len()..].find(close) {
                        Some(j) => from = start + open.len() + j + close.len(),
                        None => {
                            let opened = self.lines.line(start);
                            return Some(format!("`{close}` closing {what} (opened on line {opened})"));
                        }
                    }
                }
                None
            })
    }

    fn xml_error(&self, e: &roxmltree::Error) -> IoError {
        use roxmltree::Error as E;
        let pos = e.pos();
        let at = self.offset(pos);
        let line = pos.row as usize;
        let at_end = matches!(e, E::UnclosedRootNode | E::UnexpectedEndOfStream);
        if let Some(expected) = self.unclosed(at, at_end) {
            return self.error(self.eof_line, expected, "end of file");
        }
        let root = self.root();
        match e {
            E::DtdDetected => {
                let at = self.text.find("<!DOCTYPE").unwrap_or(at);
                let expected = "an element or comment (document types are not supported)";
                self.error(self.lines.line(at), expected, self.found(at))
            }
            E::NoRootNode => self.error(self.eof_line, "`<VTKFile …>`", "end of file"),
            E::UnclosedRootNode | E::UnexpectedEndOfStream if root.is_some() => {
                let (start, name) = root.unwrap_or_default();
                let expected = format!("`</{name}>` closing `<{name}>` from line {}", self.lines.line(start));
                self.error(self.eof_line, expected, "end of file")
            }
            _ if root.is_none_or(|(start, _)| at <= start) => {
                let at = self.text[..at].find(|c: char| !c.is_whitespace()).unwrap_or(at);
                self.error(self.lines.line(at), "`<VTKFile …>`", self.found(at))
            }
            E::UnexpectedCloseTag(expected, actual, _) => {
                let expected =
                    format!("`</{expected}>` closing `<{expected}>` from line {}", self.start_line(expected, at));
                self.error(line, expected, quoted(&format!("</{actual}>")))
            }
            E::DuplicatedAttribute(name, _) => {
                let tag = self.text[..at].rfind('<').map_or("", |lt| name_at(&self.text, lt + 1));
                self.error(line, format!("one attribute {name} in `<{tag}>`"), "a second one")
            }
            E::UnknownEntityReference(..) | E::MalformedEntityReference(_) | E::EntityReferenceLoop(_) => {
                let amp = if self.text[at..].starts_with('&') { at } else { self.text[..at].rfind('&').unwrap_or(at) };
                self.error(self.lines.line(amp), REFERENCE, self.found(amp))
            }
            _ => {
                if let Some(r) = root.and_then(|(_, name)| self.text[..at].rfind(&format!("</{name}>"))) {
                    // Past the root's end tag: only whitespace, comments and declarations may follow.
                    if self.text[r..at].matches('<').count() == 1 {
                        return self.error(line, "end of file", self.found(at));
                    }
                }
                if let Some(key) = self.text[..at].trim_end().strip_suffix('=') {
                    let key = key.trim_end();
                    let key = &key[key.rfind(|c: char| c.is_whitespace()).map_or(0, |i| i + 1)..];
                    return self.error(line, format!("a quoted value of attribute {key}"), self.found(at));
                }
                self.error(line, format!("well-formed XML ({e})"), self.found(at))
            }
        }
    }
}

/// The deepest nesting of elements read; a `.vtu` file has 6 levels, 7 with `<InformationKey>`.
const MAX_DEPTH: usize = 64;

/// The offset of the first start tag nested deeper than [`MAX_DEPTH`], if any. Comments, CDATA
/// sections and declarations are skipped; anything else this scan misreads can only make it
/// count deeper than roxmltree would go, up to where roxmltree stops at the same malformed text.
fn too_deep(text: &str) -> Option<usize> {
    let mut depth = 0usize;
    let mut at = 0;
    while let Some(i) = text[at..].find('<') {
        let lt = at + i;
        let rest = &text[lt..];
        let skip = [("<!--", "-->"), ("<![CDATA[", "]]>"), ("<?", "?>"), ("<!", ">")]
            .iter()
            .find(|(open, _)| rest.starts_with(open));
        if let Some((open, close)) = skip {
            at = rest[open.len()..].find(close).map_or(text.len(), |j| lt + open.len() + j + close.len());
        } else if rest.starts_with("</") {
            depth = depth.saturating_sub(1);
            at = lt + 2;
        } else {
            let end = rest.find('>').map_or(text.len(), |j| lt + j);
            if !text[..end].ends_with('/') {
                depth += 1;
                if depth > MAX_DEPTH {
                    return Some(lt);
                }
            }
            at = (end + 1).min(text.len()).max(lt + 1);
        }
    }
    None
}

/// What a malformed reference should have been.
const REFERENCE: &str = "a reference such as `&amp;` or `&#38;`";

/// The offset of the first character reference in `raw` to a number that is no character.
fn beyond_unicode(raw: &str) -> Option<usize> {
    raw.match_indices("&#").map(|(i, _)| i).find(|&i| {
        let digits = &raw[i + 2..];
        let (digits, radix) = match digits.strip_prefix('x') {
            Some(hex) => (hex, 16),
            None => (digits, 10),
        };
        let end = digits.find(';').unwrap_or(digits.len());
        u32::from_str_radix(&digits[..end], radix).is_ok_and(|n| char::from_u32(n).is_none())
    })
}

/// The XML name that starts at `at` (empty if none does).
fn name_at(text: &str, at: usize) -> &str {
    let rest = text.get(at..).unwrap_or("");
    let end = rest.find(|c: char| c.is_ascii_whitespace() || "/>=<\"'?!&".contains(c)).unwrap_or(rest.len());
    &rest[..end]
}
