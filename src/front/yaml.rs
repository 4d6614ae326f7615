//! A YAML document as a tree whose every node knows where it is in the file.
//!
//! We read YAML through `saphyr-parser`'s event stream rather than through a
//! serde deserializer: a verification tool has to point at the offending
//! line and column for *every* mistake, including ones inside expression
//! strings, and that needs the position of each scalar, key and collection.
//! The typed reading (unknown keys, duplicates, wrong shapes) happens in
//! [`crate::ir`] over this tree.

use super::diagnostics::{Diagnostic, Span};
use saphyr_parser::{Event, Parser, ScalarStyle};
use std::collections::HashMap;

/// How a scalar was written, which decides how columns inside it map to the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Unquoted.
    Plain,
    /// `'...'`.
    SingleQuoted,
    /// `"..."`.
    DoubleQuoted,
    /// `|` or `>` block scalar.
    Block,
}

/// The content of a node.
#[derive(Clone, Debug)]
pub enum Kind {
    /// A scalar with its text and style.
    Scalar(String, Style),
    /// A sequence.
    Seq(Vec<Node>),
    /// A mapping, entries in file order.
    Map(Vec<(Node, Node)>),
}

/// A located YAML node.
#[derive(Clone, Debug)]
pub struct Node {
    /// What the node holds.
    pub kind: Kind,
    /// Where it is.
    pub span: Span,
    /// Where its text starts in the source, when its characters can be
    /// mapped one to one (single-line plain or quoted scalar without escapes).
    pub text_origin: Option<(usize, usize)>,
}

impl Node {
    /// The scalar text, if this is a scalar.
    pub fn as_str(&self) -> Option<&str> {
        match &self.kind {
            Kind::Scalar(s, _) => Some(s),
            _ => None,
        }
    }

    /// Whether this is a YAML null (`~`, `null` or empty plain scalar).
    pub fn is_null(&self) -> bool {
        matches!(&self.kind, Kind::Scalar(s, Style::Plain) if s.is_empty() || s == "~" || s == "null" || s == "Null" || s == "NULL")
    }

    /// A short description of the node's shape, for messages.
    pub fn shape(&self) -> &'static str {
        match &self.kind {
            Kind::Scalar(..) if self.is_null() => "null",
            Kind::Scalar(..) => "a scalar",
            Kind::Seq(_) => "a list",
            Kind::Map(_) => "a mapping",
        }
    }

    /// The span of the characters `start..end` (character offsets) inside
    /// this scalar's text; the whole node when the text cannot be mapped.
    pub fn sub_span(&self, start: usize, end: usize) -> Span {
        match self.text_origin {
            Some((line, column)) => Span {
                line,
                column: column + start,
                end_line: line,
                end_column: column + end.max(start + 1),
            },
            None => self.span,
        }
    }
}

fn boxed(file: &str, span: Span, message: impl Into<String>) -> Box<Diagnostic> {
    Box::new(Diagnostic::error(file, span, message))
}

fn span_of(s: &saphyr_parser::Span) -> Span {
    Span {
        line: s.start.line(),
        column: s.start.col() + 1,
        end_line: s.end.line(),
        end_column: s.end.col() + 1,
    }
}

/// Parses one YAML document. An empty file is an empty mapping.
pub fn parse(source: &str, file: &str) -> Result<Node, Box<Diagnostic>> {
    let mut parser = Parser::new_from_str(source);
    let mut builder = Builder {
        source,
        file,
        anchors: HashMap::new(),
        nodes: 0,
        depth: 0,
        // The parser counts characters; slicing needs bytes. ASCII sources
        // (nearly all) need no table.
        char_bytes: (!source.is_ascii()).then(|| {
            source
                .char_indices()
                .map(|(b, _)| b)
                .chain([source.len()])
                .collect()
        }),
    };
    let mut root: Option<Node> = None;
    while let Some((event, span)) = builder.next(&mut parser)? {
        match event {
            Event::StreamStart | Event::DocumentStart(_) | Event::DocumentEnd | Event::Nothing => {}
            Event::StreamEnd => break,
            other => {
                if root.is_some() {
                    return Err(boxed(
                        file,
                        span_of(&span),
                        "a spec holds one YAML document; found a second",
                    ));
                }
                root = Some(builder.node(&mut parser, other, span)?);
            }
        }
    }
    Ok(root.unwrap_or(Node {
        kind: Kind::Map(Vec::new()),
        span: Span::at(1, 1, 1),
        text_origin: None,
    }))
}

/// Deepest nesting accepted: specs are shallow, and a bound keeps hostile
/// input from overflowing the stack.
const MAX_DEPTH: usize = 64;

/// Most nodes a document may hold once its aliases are expanded: far more
/// than any spec needs, and a bound keeps an alias bomb (a few hundred bytes
/// that expand to billions of nodes) from exhausting memory.
pub const MAX_NODES: usize = 1_000_000;

struct Builder<'a> {
    source: &'a str,
    file: &'a str,
    /// Anchored nodes, with their size in nodes.
    anchors: HashMap<usize, (Node, usize)>,
    depth: usize,
    /// Nodes built so far, aliases counted at their expanded size.
    nodes: usize,
    /// Byte offset of every character (and of the end), for non-ASCII
    /// sources: a character index becomes a byte index in constant time,
    /// so reading stays linear in the source.
    char_bytes: Option<Vec<usize>>,
}

type Ev<'a> = (Event<'a>, saphyr_parser::Span);

impl<'a> Builder<'a> {
    fn next(
        &self,
        parser: &mut Parser<'a, saphyr_parser::StrInput<'a>>,
    ) -> Result<Option<Ev<'a>>, Box<Diagnostic>> {
        match parser.next_event() {
            None => Ok(None),
            Some(Ok(ev)) => Ok(Some(ev)),
            Some(Err(e)) => {
                let m = e.marker();
                Err(boxed(
                    self.file,
                    Span::at(m.line(), m.col() + 1, 1),
                    format!("invalid YAML: {}", e.info()),
                ))
            }
        }
    }

    fn node(
        &mut self,
        parser: &mut Parser<'a, saphyr_parser::StrInput<'a>>,
        event: Event<'a>,
        span: saphyr_parser::Span,
    ) -> Result<Node, Box<Diagnostic>> {
        // Long by design: one arm per YAML event of the event-driven reader.
        let here = span_of(&span);
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(boxed(
                self.file,
                here,
                format!("YAML nested deeper than {MAX_DEPTH} levels"),
            ));
        }
        let first = self.nodes;
        self.grow(1, here)?;
        let node = match event {
            Event::Scalar(text, style, anchor, _tag) => {
                let style = match style {
                    ScalarStyle::Plain => Style::Plain,
                    ScalarStyle::SingleQuoted => Style::SingleQuoted,
                    ScalarStyle::DoubleQuoted => Style::DoubleQuoted,
                    _ => Style::Block,
                };
                let origin = self.text_origin(&span, &text, style);
                let node = Node {
                    kind: Kind::Scalar(text.into_owned(), style),
                    span: here,
                    text_origin: origin,
                };
                if anchor > 0 {
                    self.anchors
                        .insert(anchor, (node.clone(), self.nodes - first));
                }
                node
            }
            Event::SequenceStart(anchor, _) => {
                let mut items = Vec::new();
                let end = loop {
                    let (ev, sp) = self.expect_more(parser, here)?;
                    if let Event::SequenceEnd = ev {
                        break sp;
                    }
                    items.push(self.node(parser, ev, sp)?);
                };
                let node = Node {
                    kind: Kind::Seq(items),
                    span: join(here, span_of(&end)),
                    text_origin: None,
                };
                if anchor > 0 {
                    self.anchors
                        .insert(anchor, (node.clone(), self.nodes - first));
                }
                node
            }
            Event::MappingStart(anchor, _) => {
                let mut entries = Vec::new();
                let end = loop {
                    let (ev, sp) = self.expect_more(parser, here)?;
                    if let Event::MappingEnd = ev {
                        break sp;
                    }
                    let key = self.node(parser, ev, sp)?;
                    let (ev, sp) = self.expect_more(parser, here)?;
                    let value = self.node(parser, ev, sp)?;
                    entries.push((key, value));
                };
                let node = Node {
                    kind: Kind::Map(entries),
                    span: join(here, span_of(&end)),
                    text_origin: None,
                };
                if anchor > 0 {
                    self.anchors
                        .insert(anchor, (node.clone(), self.nodes - first));
                }
                node
            }
            Event::Alias(id) => match self.anchors.get(&id).cloned() {
                Some((n, size)) => {
                    // The alias itself was counted as one node above.
                    self.grow(size.saturating_sub(1), here)?;
                    Node { span: here, ..n }
                }
                None => {
                    return Err(boxed(self.file, here, "YAML alias to an unknown anchor"));
                }
            },
            _ => {
                return Err(boxed(self.file, here, "unexpected YAML structure"));
            }
        };
        self.depth -= 1;
        Ok(node)
    }

    /// Counts `n` more nodes, refusing a document past [`MAX_NODES`].
    fn grow(&mut self, n: usize, here: Span) -> Result<(), Box<Diagnostic>> {
        self.nodes = self.nodes.saturating_add(n);
        if self.nodes > MAX_NODES {
            return Err(boxed(
                self.file,
                here,
                format!(
                    "the YAML document expands to more than {MAX_NODES} nodes (through its aliases?)"
                ),
            ));
        }
        Ok(())
    }

    fn expect_more(
        &self,
        parser: &mut Parser<'a, saphyr_parser::StrInput<'a>>,
        opened: Span,
    ) -> Result<Ev<'a>, Box<Diagnostic>> {
        self.next(parser)?
            .ok_or_else(|| boxed(self.file, opened, "invalid YAML: unexpected end of file"))
    }

    /// Where the scalar's characters start, if they map one to one onto the
    /// source line (so expression columns can be reported exactly).
    fn text_origin(
        &self,
        span: &saphyr_parser::Span,
        text: &str,
        style: Style,
    ) -> Option<(usize, usize)> {
        let (start, end) = (span.start.index(), span.end.index());
        let byte = |c: usize| match &self.char_bytes {
            None => Some(c.min(self.source.len())),
            Some(table) => table.get(c).copied(),
        };
        let raw = self.source.get(byte(start)?..byte(end.max(start))?)?;
        let (line, col) = (span.start.line(), span.start.col() + 1);
        match style {
            Style::Plain if raw == text => Some((line, col)),
            Style::SingleQuoted | Style::DoubleQuoted => {
                let inner = raw.get(1..raw.len().saturating_sub(1))?;
                (inner == text && !inner.contains('\n')).then_some((line, col + 1))
            }
            _ => None,
        }
    }
}

fn join(a: Span, b: Span) -> Span {
    Span {
        line: a.line,
        column: a.column,
        end_line: b.end_line,
        end_column: b.end_column,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalars_know_their_columns() {
        let src = "system:\n  dynamics:\n    x: -x + y\n    y: \"2*x\"\n";
        let root = parse(src, "t.yaml").unwrap();
        let Kind::Map(top) = &root.kind else { panic!() };
        let Kind::Map(sys) = &top[0].1.kind else {
            panic!()
        };
        let Kind::Map(dyn_) = &sys[0].1.kind else {
            panic!()
        };
        assert_eq!(dyn_[0].1.text_origin, Some((3, 8)));
        assert_eq!(dyn_[1].1.text_origin, Some((4, 9)));
        assert_eq!(dyn_[0].1.sub_span(5, 6).column, 13);
    }

    #[test]
    fn invalid_yaml_is_located() {
        let err = parse("a: [1, 2\nb: 3\n", "t.yaml").unwrap_err();
        assert!(err.message.starts_with("invalid YAML"), "{}", err.message);
        assert!(err.line >= 1);
    }
}
