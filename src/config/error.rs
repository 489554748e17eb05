//! What can be wrong with a scenario, and how it is shown: one line naming the file, the key
//! and what is allowed, with any echoed input cut short.

use super::builtin;

/// Longest stretch of the user's input echoed inside a message, characters. Parser messages
/// quote the offending value or line; a 200 KB line is cut to this.
pub const MAX_ECHO_CHARS: usize = 40;

/// Longest message shown for one error, characters (after echoes are cut).
pub const MAX_MESSAGE_CHARS: usize = 400;

/// Everything wrong with a scenario, reported to the user as one line.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read the scenario file: {source}")]
    Io {
        /// The file named by the user.
        file: String,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The file is too large, a device, or not text.
    #[error(transparent)]
    Input(crate::input::InputError),
    /// The text is not valid TOML. The parser's own error is not kept as a source: it quotes
    /// the whole offending line, which may be any length; `msg` is its one-line summary.
    #[error("{file}: not a valid TOML file: {msg}")]
    Syntax {
        /// The file named by the user.
        file: String,
        /// The parser's message (with line and column), on one line, echoes cut short.
        msg: String,
    },
    /// A key has a wrong type, an unknown name or a value out of range.
    #[error("{file}: key `{key}`: {msg}")]
    Invalid {
        /// The file named by the user.
        file: String,
        /// Dotted path of the key (`robot.start.x`).
        key: String,
        /// What is wrong and what is allowed.
        msg: String,
    },
    /// A `--set` argument is malformed.
    #[error("--set {arg}: {msg}")]
    BadSet {
        /// The argument as typed (cut short if long).
        arg: String,
        /// What is wrong and what is allowed.
        msg: String,
    },
    /// A built-in scenario name that does not exist.
    #[error("no built-in scenario named `{0}` (built-in: {names})", names = builtin::names().join(", "))]
    UnknownBuiltin(String),
}

/// One key with a value out of range or inconsistent with another key: what
/// [`Scenario::validate`](super::Scenario::validate) and the stages' own checks report. It
/// becomes [`ConfigError::Invalid`] once the file is known ([`InvalidKey::in_file`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("key `{key}`: {msg}")]
pub struct InvalidKey {
    /// Dotted path of the key (`robot.start.x`).
    pub key: String,
    /// What is wrong and what is allowed.
    pub msg: String,
}

impl InvalidKey {
    /// A failure of `key` with message `msg`.
    pub fn new(key: impl Into<String>, msg: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            msg: msg.into(),
        }
    }

    /// The same failure, reported against `file`.
    pub fn in_file(self, file: &str) -> ConfigError {
        ConfigError::Invalid {
            file: file.to_string(),
            key: self.key,
            msg: self.msg,
        }
    }
}

/// `s` cut to at most `max` characters, with `...` marking the cut.
pub fn clip(s: &str, max: usize) -> String {
    if s.chars().count() <= max {
        return s.to_string();
    }
    let mut out: String = s.chars().take(max.saturating_sub(3)).collect();
    out.push_str("...");
    out
}

/// A parser message fit for one line: every quoted stretch (between backticks or double
/// quotes) cut to [`MAX_ECHO_CHARS`], control characters shown as spaces, and the whole cut
/// to [`MAX_MESSAGE_CHARS`].
pub fn tame(msg: &str) -> String {
    let mut out = String::with_capacity(msg.len().min(4 * MAX_MESSAGE_CHARS));
    let mut quote: Option<char> = None;
    let mut run = 0usize;
    for c in msg.chars() {
        let c = if c.is_control() { ' ' } else { c };
        match quote {
            Some(q) if c == q => {
                quote = None;
                out.push(c);
            }
            Some(_) => {
                run += 1;
                if run <= MAX_ECHO_CHARS {
                    out.push(c);
                } else if run == MAX_ECHO_CHARS + 1 {
                    out.push_str("...");
                }
            }
            None => {
                if c == '`' || c == '"' {
                    quote = Some(c);
                    run = 0;
                }
                out.push(c);
            }
        }
        if out.len() > 8 * MAX_MESSAGE_CHARS {
            break;
        }
    }
    clip(&out, MAX_MESSAGE_CHARS)
}

/// A parser message on one line, without the trailing "in `key`" that repeats the key.
pub fn one_line(msg: &str) -> String {
    msg.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("in `"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The TOML parser's error as one short line: line, column and reason, and the start of the
/// offending line (the parser's own message quotes the whole line, which may be 200 KB).
pub fn syntax_message(text: &str, e: &toml::de::Error) -> String {
    let Some(span) = e.span() else {
        return tame(&one_line(&e.to_string()));
    };
    let at = span.start.min(text.len());
    let before = text.get(..at).unwrap_or(text);
    let line_no = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = text
        .get(line_start..at)
        .map_or(1, |s| s.chars().count() + 1);
    let line = text
        .get(line_start..)
        .and_then(|s| s.lines().next())
        .unwrap_or("");
    format!(
        "TOML parse error at line {line_no}, column {column}: {} (line {line_no}: `{}`)",
        tame(&one_line(e.message())),
        clip(&tame(line.trim_end()), MAX_ECHO_CHARS + 3)
    )
}

/// A number as messages show it: plain (`40`, `0.01`) unless very large or very small, then
/// with an exponent (`1e308`, not 309 digits).
pub fn num(x: f64) -> String {
    if x.is_finite() && x != 0.0 && !(1.0e-4..1.0e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_marks_the_cut() {
        assert_eq!(clip("abc", 3), "abc");
        assert_eq!(clip("abcdef", 5), "ab...");
        assert_eq!(clip("ééééé", 4), "é...");
    }

    #[test]
    fn tame_cuts_long_quotes_and_keeps_the_rest() {
        let long = "x".repeat(5000);
        let m = tame(&format!(
            "unknown variant `{long}`, expected one of `truth`, `camera`"
        ));
        assert!(m.len() < 150, "{m}");
        assert!(m.contains("expected one of `truth`, `camera`"), "{m}");
        assert!(
            m.contains(&format!("`{}...`", "x".repeat(MAX_ECHO_CHARS))),
            "{m}"
        );
        assert!(!tame("a\nb\tc").chars().any(char::is_control));
    }

    #[test]
    fn syntax_message_names_line_column_and_reason() {
        let text = "a = 1\nb = \"x\n";
        let e = text.parse::<toml::Table>().unwrap_err();
        let m = syntax_message(text, &e);
        assert!(m.starts_with("TOML parse error at line 2, column "), "{m}");
        assert!(m.contains("(line 2: `b = \"x`)"), "{m}");
    }
}
