//! Located diagnostics and their rendering (file:line:col with a caret).

use serde::Serialize;
use std::fmt::Write as _;

pub use crate::ir::Span;

/// How serious a diagnostic is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// The spec cannot be used.
    Error,
    /// The spec is usable but probably not what was meant.
    Warning,
}

/// One located message about a spec.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Diagnostic {
    /// Error or warning.
    pub severity: Severity,
    /// What is wrong, in one sentence.
    pub message: String,
    /// The file the span refers to.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// The full span (for rendering).
    #[serde(skip)]
    pub span: Span,
    /// Optional advice on how to fix it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub help: Option<String>,
}

impl Diagnostic {
    /// An error at `span` in `file`.
    pub fn error(file: &str, span: Span, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Error,
            message: message.into(),
            file: file.to_string(),
            line: span.line,
            column: span.column,
            span,
            help: None,
        }
    }

    /// A warning at `span` in `file`.
    pub fn warning(file: &str, span: Span, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(file, span, message)
        }
    }

    /// Adds a help line.
    pub fn with_help(mut self, help: impl Into<String>) -> Diagnostic {
        self.help = Some(help.into());
        self
    }

    /// Renders in the familiar compiler style:
    ///
    /// ```text
    /// error: unknown variable `z`
    ///   --> spec/bad.yaml:7:13
    ///    |
    ///  7 |     x: -x + z
    ///    |             ^
    /// ```
    pub fn render(&self, source: &str) -> String {
        self.render_line(source.lines().nth(self.line.saturating_sub(1)))
    }

    /// [`Diagnostic::render`] given the text of the diagnostic's line. A
    /// line longer than [`RENDER_WIDTH`] characters is shown as a window
    /// around the caret.
    pub fn render_line(&self, line: Option<&str>) -> String {
        let kind = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        let mut out = format!("{kind}: {}\n", self.message);
        let number = self.line.to_string();
        let pad = " ".repeat(number.len());
        let _ = writeln!(out, "{pad}--> {}:{}:{}", self.file, self.line, self.column);
        if let Some(text) = line {
            let chars: Vec<char> = text.chars().collect();
            let width = chars.len();
            let start = self.column.saturating_sub(1).min(width);
            let end = if self.span.end_line == self.span.line {
                self.span.end_column.saturating_sub(1)
            } else {
                width
            };
            let len = end.saturating_sub(start).max(1);
            // A window of the line around the caret, marked where cut.
            let from = start.saturating_sub(RENDER_WIDTH / 2).min(width);
            let to = (from + RENDER_WIDTH).min(width);
            let shown: String = chars[from..to].iter().collect();
            let (lead, tail) = (
                if from > 0 { "..." } else { "" },
                if to < width { "..." } else { "" },
            );
            let caret_len = len.min(to.saturating_sub(start).max(1));
            let _ = writeln!(out, "{pad} |");
            let _ = writeln!(out, "{number} | {lead}{shown}{tail}");
            let _ = writeln!(
                out,
                "{pad} | {}{}",
                " ".repeat(lead.len() + start - from),
                "^".repeat(caret_len)
            );
        }
        if let Some(help) = &self.help {
            let _ = writeln!(out, "{pad} = help: {help}");
        }
        out
    }
}

/// Widest source excerpt shown under a diagnostic, in characters.
pub const RENDER_WIDTH: usize = 120;

/// Collects diagnostics while a spec is checked, so that one run reports as
/// many independent problems as it can find.
#[derive(Debug, Default)]
pub struct Diagnostics {
    file: String,
    items: Vec<Diagnostic>,
}

impl Diagnostics {
    /// An empty collection for `file`.
    pub fn new(file: &str) -> Diagnostics {
        Diagnostics {
            file: file.to_string(),
            items: Vec::new(),
        }
    }

    /// The file name diagnostics are reported against.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// Records an error at `span`.
    pub fn error(&mut self, span: Span, message: impl Into<String>) {
        let d = Diagnostic::error(&self.file, span, message);
        self.items.push(d);
    }

    /// Records an error with a help line.
    pub fn error_help(&mut self, span: Span, message: impl Into<String>, help: impl Into<String>) {
        let d = Diagnostic::error(&self.file, span, message).with_help(help);
        self.items.push(d);
    }

    /// Records a prepared diagnostic.
    pub fn push(&mut self, d: Diagnostic) {
        self.items.push(d);
    }

    /// Whether any error was recorded.
    pub fn has_errors(&self) -> bool {
        self.items.iter().any(|d| d.severity == Severity::Error)
    }

    /// Number of recorded diagnostics.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The diagnostics, in source order (stable for equal positions).
    pub fn into_sorted(mut self) -> Vec<Diagnostic> {
        self.items.sort_by_key(|d| (d.line, d.column));
        self.items
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_caret_under_span() {
        let src = "a: 1\nb: -x + z\n";
        let d = Diagnostic::error("f.yaml", Span::at(2, 9, 1), "unknown variable `z`");
        let r = d.render(src);
        assert!(r.contains("--> f.yaml:2:9"), "{r}");
        assert!(r.contains("2 | b: -x + z\n  |         ^\n"), "{r}");
    }
}
