//! Config errors that say where: file, line, column, key, and what was expected. Shared
//! by every config file of tandem (the mission's here, the deployment's in
//! `tandem-deploy`), so that all of them report errors alike.

use std::fmt;
use std::ops::Range;
use std::path::Path;

/// A config error. Displays as `file:line:column: key: message`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigError {
    /// The config file (or `--set` for a command-line override).
    pub file: String,
    /// 1-based line, 0 when unknown.
    pub line: usize,
    /// 1-based column, 0 when unknown.
    pub column: usize,
    /// The key the error is about, as a path (`tasks.align.gain`).
    pub key: String,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.column)?;
        }
        if !self.key.is_empty() {
            write!(f, ": {}", self.key)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for ConfigError {}

/// A config file's name (as errors give it) and its text; an unreadable file is a config
/// error naming it.
pub fn read_config(path: &Path) -> Result<(String, String), ConfigError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
        file: name.clone(),
        line: 0,
        column: 0,
        key: String::new(),
        message: format!("cannot read: {e}"),
    })?;
    Ok((name, text))
}

/// Source text and its name, to turn byte spans into lines and columns.
#[derive(Clone, Copy)]
pub struct Source<'a> {
    /// The file name errors give.
    pub name: &'a str,
    /// The whole text, which spans index.
    pub text: &'a str,
}

impl Source<'_> {
    /// 1-based line and column of byte offset `at`.
    pub fn position(&self, at: usize) -> (usize, usize) {
        let at = at.min(self.text.len());
        let before = &self.text[..at];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, column)
    }

    /// An error at `span` about `key`.
    pub fn error(
        &self,
        span: Range<usize>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> ConfigError {
        let (line, column) = self.position(span.start);
        ConfigError {
            file: self.name.to_string(),
            line,
            column,
            key: key.into(),
            message: message.into(),
        }
    }

    /// Converts a TOML/serde error, recovering the key from the line it points at.
    pub fn toml_error(&self, err: &toml::de::Error) -> ConfigError {
        let message = err.message().trim().to_string();
        match err.span() {
            Some(span) => {
                let key = self.key_at(span.start);
                self.error(span, key, message)
            }
            None => ConfigError {
                file: self.name.to_string(),
                line: 0,
                column: 0,
                key: String::new(),
                message,
            },
        }
    }

    /// The dotted key of the assignment or table header on the line containing `at`.
    fn key_at(&self, at: usize) -> String {
        let start = self.text[..at.min(self.text.len())]
            .rfind('\n')
            .map_or(0, |i| i + 1);
        let line = self.text[start..].lines().next().unwrap_or("").trim();
        if line.starts_with('[') {
            return line
                .trim_matches(|c| c == '[' || c == ']')
                .trim()
                .to_string();
        }
        match line.split_once('=') {
            Some((key, _)) => {
                let key = key.trim();
                match self.enclosing_table(start) {
                    Some(table) => format!("{table}.{key}"),
                    None => key.to_string(),
                }
            }
            None => String::new(),
        }
    }

    /// The header of the table that the line starting at `line_start` belongs to.
    fn enclosing_table(&self, line_start: usize) -> Option<String> {
        self.text[..line_start]
            .lines()
            .rev()
            .map(str::trim)
            .find(|l| l.starts_with('['))
            .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string())
    }
}
