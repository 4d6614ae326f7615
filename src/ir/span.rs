//! Source locations carried by the checked spec, so that later stages can
//! point at what a user wrote.

use serde::Serialize;

/// A position range in a source file: 1-based line and column (columns count
/// characters), end exclusive. Multi-line ranges underline to the end of the
/// first line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Default)]
pub struct Span {
    /// First line (1-based).
    pub line: usize,
    /// First column (1-based, in characters).
    pub column: usize,
    /// Line of the end position.
    pub end_line: usize,
    /// Column just past the last character (1-based).
    pub end_column: usize,
}

impl Span {
    /// A span of `len` characters starting at `line:column`.
    pub fn at(line: usize, column: usize, len: usize) -> Span {
        Span {
            line,
            column,
            end_line: line,
            end_column: column + len.max(1),
        }
    }
}
