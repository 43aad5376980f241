//! Command-line conventions of the std binaries (`dsguard`, `dsguard-sim`,
//! `dsguard-hil`): one-line diagnostics on stderr that never panic (a
//! closed stderr is ignored), a quiet end on a closed stdout, and clap's
//! errors on one line.

use std::io::Write;

/// Longest time between two progress lines of a long stage on a stderr
/// that is not a terminal (ms): a log or a pipe then still shows that the
/// work goes on.
pub const PROGRESS_EVERY_MS: u64 = 10_000;

/// Writes `prog: msg` as one line on stderr; write errors (a closed pipe)
/// are ignored: there is nowhere left to report them.
pub fn say(prog: &str, msg: &str) {
    let line = crate::text::escape_controls(msg);
    let _ = writeln!(std::io::stderr().lock(), "{prog}: {line}");
}

/// Writes each loader warning as one line `prog: warning: ...` on stderr.
pub fn say_warnings(prog: &str, warnings: &[crate::urdf::Warning]) {
    for w in warnings {
        say(prog, &format!("warning: {w}"));
    }
}

/// Whether an output error is a closed pipe (the reader has gone, as with
/// `| head`): the program then ends quietly with status 0.
pub fn closed_pipe(e: &std::io::Error) -> bool {
    e.kind() == std::io::ErrorKind::BrokenPipe
}

/// Reports a panic (a bug) on one line, without a trace, never panicking
/// itself (which would abort).
pub fn install_panic_hook(prog: &'static str) {
    std::panic::set_hook(Box::new(move |info| {
        say(prog, &format!("internal error: {info}"));
    }));
}

/// Parses the command line of `prog`. `Err` carries the exit status to end
/// with: 0 after `--help` / `--version` (printed here), 2 after an argument
/// error (reported here on one line).
pub fn parse_args<C: clap::Parser>(prog: &str) -> Result<C, std::process::ExitCode> {
    parse_args_or(prog, 2)
}

/// [`parse_args`] with `usage_status` as the status after an argument
/// error, for a program whose status 2 already means something else
/// (`dsguard-hil`: a case differs from its expectation).
pub fn parse_args_or<C: clap::Parser>(
    prog: &str,
    usage_status: u8,
) -> Result<C, std::process::ExitCode> {
    C::try_parse().map_err(|e| match clap_error_line(&e) {
        None => std::process::ExitCode::SUCCESS,
        Some(msg) => {
            say(prog, &format!("error: {msg} (see {prog} --help)"));
            std::process::ExitCode::from(usage_status)
        }
    })
}

/// clap's error as one line without its usage block; `None` for `--help`
/// and `--version`, which are printed (to stdout) here.
pub fn clap_error_line(e: &clap::Error) -> Option<String> {
    use clap::error::ErrorKind as K;
    if matches!(e.kind(), K::DisplayHelp | K::DisplayVersion) {
        let _ = e.print();
        return None;
    }
    if e.kind() == K::DisplayHelpOnMissingArgumentOrSubcommand {
        return Some("missing subcommand".to_owned());
    }
    let text = e.to_string();
    let parts: Vec<&str> = text
        .lines()
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more"))
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    let joined = parts.join(" ");
    let msg = joined.trim_start_matches("error: ");
    Some(if msg.is_empty() {
        "invalid arguments".to_owned()
    } else {
        msg.to_owned()
    })
}
