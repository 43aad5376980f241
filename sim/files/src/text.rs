//! Bounded reading of text files and one-line diagnostics about them.
//!
//! Every std process reads robot, scenario and configuration files the same
//! way: at most a stated number of bytes of UTF-8, errors on one line that
//! name the path, control characters from the file escaped so a hostile name
//! cannot break the line.

/// Largest scenario file accepted (bytes): 1 MiB.
pub const MAX_SCENARIO_BYTES: usize = 1 << 20;

/// Reads at most `max` bytes of UTF-8 text, without a leading byte-order
/// mark; a longer (or endless) file is an error naming the path, as are
/// I/O errors.
///
/// # Errors
/// One line: `<path>: <problem>`.
pub fn read_text_file(path: &std::path::Path, max: usize) -> Result<String, String> {
    use std::io::Read;
    let err = |m: String| format!("{}: {m}", path.display());
    let file = std::fs::File::open(path).map_err(|e| err(e.to_string()))?;
    let mut bytes = Vec::new();
    file.take(max as u64 + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| err(e.to_string()))?;
    if bytes.len() > max {
        return Err(err(format!("longer than {max} bytes")));
    }
    let text = String::from_utf8(bytes).map_err(|e| {
        err(format!(
            "not UTF-8 text (byte {})",
            e.utf8_error().valid_up_to()
        ))
    })?;
    // A byte-order mark (U+FEFF, written by some Windows editors) is not
    // part of the text: JSON readers would refuse it at "line 1 column 1".
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_owned(),
        None => text,
    })
}

/// A TOML error on one line: its message and, when known, its line.
pub fn toml_error_line(e: &toml::de::Error, text: Option<&str>) -> String {
    // The line number and the line itself, which names the key.
    let at = match (e.span(), text) {
        (Some(sp), Some(t)) => {
            let before = t.get(..sp.start).unwrap_or_default();
            let line = before.matches('\n').count() + 1;
            let start = before.rfind('\n').map_or(0, |i| i + 1);
            let src: String = t
                .get(start..)
                .unwrap_or_default()
                .lines()
                .next()
                .unwrap_or_default()
                .trim()
                .chars()
                .take(60)
                .collect();
            if src.is_empty() {
                format!(" (line {line})")
            } else {
                format!(" (line {line}: {src})")
            }
        }
        _ => String::new(),
    };
    let msg = e.message().split_whitespace().collect::<Vec<_>>().join(" ");
    escape_controls(&format!("{msg}{at}"))
}

/// `s` with every control character written as `\u{..}` (`\n` for line breaks).
pub fn escape_controls(s: &str) -> String {
    if !s
        .chars()
        .any(|c| c.is_control() || c == '\u{2028}' || c == '\u{2029}')
    {
        return s.to_owned();
    }
    s.chars()
        .map(|c| match c {
            '\n' => "\\n".to_owned(),
            '\r' => "\\r".to_owned(),
            '\t' => "\\t".to_owned(),
            c if c.is_control() || c == '\u{2028}' || c == '\u{2029}' => {
                c.escape_unicode().to_string()
            }
            c => c.to_string(),
        })
        .collect()
}
