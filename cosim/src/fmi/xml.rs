//! A small element tree read with quick-xml: enough structure for
//! `modelDescription.xml`, with the line of every element for error
//! messages. Text content, comments, processing instructions and the
//! declaration are dropped (the FMI 2.0 schema keeps everything in
//! attributes).

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

/// One element: its name, attributes in document order, child elements and
/// the line it starts on (1-based).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Element {
    pub name: String,
    pub attributes: Vec<(String, String)>,
    pub children: Vec<Element>,
    pub line: usize,
}

impl Element {
    /// The value of attribute `name`, if present.
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    /// The child elements called `name`, in document order.
    pub fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }

    /// The first child element called `name`.
    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }
}

/// Parses `text` (a leading byte-order mark is skipped) into its root
/// element. Errors are messages with the line.
pub(crate) fn parse(text: &str) -> Result<Element, String> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = Lines::new(text);
    let mut reader = Reader::from_str(text);
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;
    loop {
        let before = lines.at(reader.buffer_position());
        let event = reader.read_event().map_err(|e| {
            format!(
                "line {}: malformed XML: {e}",
                lines.at(reader.error_position())
            )
        })?;
        match event {
            Event::Start(start) => stack.push(element(&start, before)?),
            Event::Empty(start) => {
                let element = element(&start, before)?;
                attach(&mut stack, &mut root, element, before)?;
            }
            Event::End(_) => {
                // quick-xml checks that end tags match their start tags.
                let element = stack
                    .pop()
                    .ok_or_else(|| format!("line {before}: unexpected end tag"))?;
                attach(&mut stack, &mut root, element, before)?;
            }
            Event::Eof => break,
            Event::Text(_)
            | Event::CData(_)
            | Event::Comment(_)
            | Event::Decl(_)
            | Event::PI(_)
            | Event::DocType(_)
            | Event::GeneralRef(_) => {}
        }
    }
    if let Some(open) = stack.last() {
        return Err(format!(
            "line {}: element <{}> is not closed",
            open.line, open.name
        ));
    }
    root.ok_or_else(|| "no root element".to_owned())
}

/// The line (1-based) of byte offsets into a text, counted as the reader
/// moves on: each call counts the newlines since the previous call's
/// offset, so reading a whole document costs one pass over it (counting
/// from the start for every element made loading quadratic in the file's
/// size). An offset before the previous one (an error's position) is
/// counted from the start.
#[derive(Debug)]
struct Lines<'a> {
    text: &'a [u8],
    offset: usize,
    line: usize,
}

impl<'a> Lines<'a> {
    fn new(text: &'a str) -> Self {
        Self {
            text: text.as_bytes(),
            offset: 0,
            line: 1,
        }
    }

    fn at(&mut self, offset: u64) -> usize {
        let end = usize::try_from(offset)
            .unwrap_or(usize::MAX)
            .min(self.text.len());
        if end < self.offset {
            return newlines(&self.text[..end]) + 1;
        }
        self.line += newlines(&self.text[self.offset..end]);
        self.offset = end;
        self.line
    }
}

fn newlines(bytes: &[u8]) -> usize {
    bytes.iter().filter(|&&b| b == b'\n').count()
}

fn attach(
    stack: &mut [Element],
    root: &mut Option<Element>,
    element: Element,
    line: usize,
) -> Result<(), String> {
    match stack.last_mut() {
        Some(parent) => parent.children.push(element),
        None if root.is_none() => *root = Some(element),
        None => {
            return Err(format!(
                "line {line}: a second root element <{}>",
                element.name
            ))
        }
    }
    Ok(())
}

fn element(start: &BytesStart<'_>, line: usize) -> Result<Element, String> {
    let name = String::from_utf8_lossy(start.name().as_ref()).into_owned();
    let mut attributes = Vec::new();
    for attr in start.attributes() {
        let attr = attr.map_err(|e| format!("line {line}: <{name}>: malformed attribute: {e}"))?;
        let key = String::from_utf8_lossy(attr.key.as_ref()).into_owned();
        let value = attr
            .unescape_value()
            .map_err(|e| format!("line {line}: <{name} {key}>: bad value: {e}"))?
            .into_owned();
        attributes.push((key, value));
    }
    Ok(Element {
        name,
        attributes,
        children: Vec::new(),
        line,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tree_with_lines_skipping_bom_comments_and_text() {
        let root = parse(
            "\u{feff}<?xml version=\"1.0\"?>\n<!-- c -->\n<a x=\"1&amp;2\">\n  text<b/>\n  <c y='z'><d/></c>\n</a>\n",
        )
        .expect("parses");
        assert_eq!(root.name, "a");
        assert_eq!(root.attr("x"), Some("1&2"));
        assert_eq!(root.line, 3);
        let names: Vec<&str> = root.children.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["b", "c"]);
        assert_eq!(root.children[1].line, 5);
        assert_eq!(root.children[1].children[0].name, "d");
    }

    #[test]
    fn mismatched_and_unclosed_tags_are_errors_with_a_line() {
        let e = parse("<a>\n<b></c>\n</a>").expect_err("mismatch");
        assert!(e.starts_with("line 2"), "{e}");
        let e = parse("<a>\n<b>").expect_err("unclosed");
        assert!(e.contains("not closed"), "{e}");
    }

    #[test]
    fn lines_are_counted_forwards_and_back() {
        let text = "a\nb\n\nc";
        let mut lines = Lines::new(text);
        assert_eq!(lines.at(0), 1);
        assert_eq!(lines.at(2), 2);
        assert_eq!(lines.at(2), 2);
        assert_eq!(lines.at(7), 4);
        assert_eq!(lines.at(3), 2, "an earlier offset, from the start");
        assert_eq!(lines.at(99), 4, "clamped to the end");
    }
}
