//! [`ConfigError`]: one message that names the key, the value, what is allowed and the fix.

use std::path::PathBuf;

/// Why a configuration was refused.
///
/// `path` is the key path as a person would type it (`axis[1].observer.dob-cutoff-hz`,
/// indices from 0), or `line L, column C` for a TOML syntax error. `message` says what
/// the value is, what is allowed and how to fix it, so the daemon can print it as is.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{}{message}", file_prefix(.file.as_deref()), key_prefix(.path, *.line))]
pub struct ConfigError {
    pub path: String,
    pub message: String,
    /// Line of the offending key in the file (1-based), when the key is in the file.
    pub line: Option<usize>,
    /// The file, when the text came from one.
    pub file: Option<PathBuf>,
}

impl ConfigError {
    /// An error at `path` (no file or line known yet).
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            message: message.into(),
            line: None,
            file: None,
        }
    }

    /// The same error, attributed to `file`.
    pub fn in_file(mut self, file: impl Into<PathBuf>) -> Self {
        self.file = Some(file.into());
        self
    }
}

/// `FILE: ` when the text came from a file.
fn file_prefix(file: Option<&std::path::Path>) -> String {
    file.map_or_else(String::new, |f| format!("{}: ", f.display()))
}

/// `KEY (line L): ` for a key path, with its line when known.
fn key_prefix(path: &str, line: Option<usize>) -> String {
    match (path.is_empty(), line) {
        (true, _) => String::new(),
        (false, Some(line)) => format!("{path} (line {line}): "),
        (false, None) => format!("{path}: "),
    }
}

/// 1-based line and column of byte offset `index` in `text` (columns count characters).
pub fn line_column(text: &str, index: usize) -> (usize, usize) {
    let mut index = index.min(text.len());
    while !text.is_char_boundary(index) {
        index -= 1;
    }
    let before = &text[..index];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_column_counts_from_one() {
        let t = "a = 1\nbé = 2\n";
        assert_eq!(line_column(t, 0), (1, 1));
        assert_eq!(line_column(t, 6), (2, 1));
        // 'é' is two bytes: byte 9 is the column of ' ' after "bé".
        assert_eq!(line_column(t, 9), (2, 3));
        assert_eq!(line_column(t, 1000), (3, 1));
    }

    #[test]
    fn display_names_file_path_and_line() {
        let mut e = ConfigError::new("bus.bitrate", "too fast").in_file("x.toml");
        e.line = Some(4);
        assert_eq!(e.to_string(), "x.toml: bus.bitrate (line 4): too fast");
        assert_eq!(ConfigError::new("", "empty").to_string(), "empty");
    }
}
