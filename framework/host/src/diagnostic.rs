//! Source texts, spans and the diagnostics that point into them.
//!
//! A pipeline is checked completely before anything runs, and every problem
//! found is kept (not just the first), each with the file, line and column
//! it concerns. The texts are the pipeline file itself and the command-line
//! overrides (`--set node.param=value`), which get a source of their own so
//! a bad override is shown with a caret under the override.

use crate::codes::Code;
use miette::{Diagnostic, LabeledSpan, NamedSource, Severity, SourceCode};
use std::fmt;
use std::sync::Arc;

/// Index of a source text in [`Sources`].
pub type SourceId = usize;

/// A byte range in one source text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Span {
    /// Which text.
    pub source: SourceId,
    /// First byte.
    pub start: usize,
    /// One past the last byte.
    pub end: usize,
}

impl Span {
    /// A span in `source`.
    pub fn new(source: SourceId, range: std::ops::Range<usize>) -> Self {
        Span {
            source,
            start: range.start,
            end: range.end,
        }
    }
}

/// The texts diagnostics point into.
#[derive(Debug, Clone, Default)]
pub struct Sources {
    texts: Vec<(String, Arc<str>)>,
}

impl Sources {
    /// Adds a text and returns its id.
    pub fn add(&mut self, name: impl Into<String>, text: impl Into<Arc<str>>) -> SourceId {
        self.texts.push((name.into(), text.into()));
        self.texts.len() - 1
    }

    /// The name of a text (a file path, or `--set`).
    pub fn name(&self, id: SourceId) -> &str {
        &self.texts[id].0
    }

    /// A text.
    pub fn text(&self, id: SourceId) -> &Arc<str> {
        &self.texts[id].1
    }

    /// `name:line:column` of a span's start (1-based).
    pub fn location(&self, span: Span) -> String {
        let text = self.text(span.source);
        let before = &text[..span.start.min(text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map(|l| l.chars().count()).unwrap_or(0) + 1;
        format!("{}:{line}:{column}", self.name(span.source))
    }
}

/// One problem found in a pipeline.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Stable identifier (`mmpipe::unknown_op`): see [`Code`].
    pub code: Code,
    /// What is wrong, in one sentence.
    pub message: String,
    /// Where, with a short label each; the first is the primary location.
    pub labels: Vec<(Span, String)>,
    /// How to fix it.
    pub help: Option<String>,
    /// Warnings do not stop a run.
    pub warning: bool,
}

impl Problem {
    /// An error at `span`.
    pub fn error(code: Code, message: impl Into<String>, span: Span, label: impl Into<String>) -> Self {
        Problem {
            code,
            message: message.into(),
            labels: vec![(span, label.into())],
            help: None,
            warning: false,
        }
    }

    /// Adds a hint.
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }

    /// Adds a secondary label.
    pub fn with_label(mut self, span: Span, label: impl Into<String>) -> Self {
        self.labels.push((span, label.into()));
        self
    }

    /// Marks the problem as a warning.
    pub fn as_warning(mut self) -> Self {
        self.warning = true;
        self
    }

    /// Binds the problem to its source text for rendering.
    pub fn report<'a>(&'a self, sources: &'a Sources) -> ProblemReport<'a> {
        let id = self.labels.first().map(|(s, _)| s.source).unwrap_or(0);
        ProblemReport {
            problem: self,
            source: NamedSource::new(sources.name(id), sources.text(id).clone()),
            location: self.labels.first().map(|(s, _)| sources.location(*s)),
        }
    }
}

/// A [`Problem`] with its source, as a miette diagnostic.
#[derive(Debug)]
pub struct ProblemReport<'a> {
    problem: &'a Problem,
    source: NamedSource<Arc<str>>,
    location: Option<String>,
}

impl ProblemReport<'_> {
    /// `file:line:column` of the primary label.
    pub fn location(&self) -> Option<&str> {
        self.location.as_deref()
    }
}

impl fmt::Display for ProblemReport<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.problem.message)
    }
}

impl std::error::Error for ProblemReport<'_> {}

impl Diagnostic for ProblemReport<'_> {
    fn code<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        Some(Box::new(self.problem.code.as_str()))
    }

    fn severity(&self) -> Option<Severity> {
        Some(if self.problem.warning {
            Severity::Warning
        } else {
            Severity::Error
        })
    }

    fn help<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        self.problem
            .help
            .as_ref()
            .map(|h| Box::new(h) as Box<dyn fmt::Display>)
    }

    fn source_code(&self) -> Option<&dyn SourceCode> {
        Some(&self.source)
    }

    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let primary = self.problem.labels.first().map(|(s, _)| s.source);
        Some(Box::new(
            self.problem
                .labels
                .iter()
                .filter(move |(s, _)| Some(s.source) == primary)
                .enumerate()
                .map(|(i, (span, label))| {
                    let len = span.end.saturating_sub(span.start);
                    let label = (!label.is_empty()).then(|| label.clone());
                    if i == 0 {
                        LabeledSpan::new_primary_with_span(label, (span.start, len))
                    } else {
                        LabeledSpan::new_with_span(label, (span.start, len))
                    }
                }),
        ))
    }
}

/// Renders problems for a terminal (`color`) or for plain text (logs and
/// snapshot tests), in order, separated by blank lines.
pub fn render(problems: &[Problem], sources: &Sources, color: bool) -> String {
    let theme = if color {
        miette::GraphicalTheme::unicode()
    } else {
        miette::GraphicalTheme::unicode_nocolor()
    };
    let handler = miette::GraphicalReportHandler::new_themed(theme)
        .with_width(100)
        .with_links(false);
    let mut out = String::new();
    for p in problems {
        let report = p.report(sources);
        let _ = handler.render_report(&mut out, &report);
        out.push('\n');
    }
    out
}

/// Edit distance counting a swap of neighbours as one edit (optimal string
/// alignment), for "did you mean" hints.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let w = b.len() + 1;
    let mut d = vec![0usize; (a.len() + 1) * w];
    for i in 0..=a.len() {
        d[i * w] = i;
    }
    for (j, cell) in d.iter_mut().enumerate().take(w) {
        *cell = j;
    }
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut best = (d[(i - 1) * w + j] + 1)
                .min(d[i * w + j - 1] + 1)
                .min(d[(i - 1) * w + j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                best = best.min(d[(i - 2) * w + j - 2] + 1);
            }
            d[i * w + j] = best;
        }
    }
    d[a.len() * w + b.len()]
}

/// `n` and a noun, plural unless `n` is 1: `counted(1, "map")` is
/// `1 map`, `counted(3, "map")` is `3 maps`.
pub fn counted(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// The closest candidate to `word`, if it is close enough to be a typo.
pub fn did_you_mean<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| (edit_distance(word, c), c))
        .filter(|(d, c)| *d <= (c.len().max(word.len()) / 3).max(1))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locations_are_one_based() {
        let mut s = Sources::default();
        let id = s.add("p.toml", "a = 1\nbb = 2\n");
        assert_eq!(s.location(Span::new(id, 6..8)), "p.toml:2:1");
        assert_eq!(s.location(Span::new(id, 11..12)), "p.toml:2:6");
    }

    #[test]
    fn typos_are_matched() {
        assert_eq!(
            did_you_mean("erod", ["dilate", "erode", "gaussian"]),
            Some("erode")
        );
        assert_eq!(did_you_mean("sgima", ["sigma", "truncate"]), Some("sigma"));
        assert_eq!(did_you_mean("zzzzzz", ["erode"]), None);
    }
}
