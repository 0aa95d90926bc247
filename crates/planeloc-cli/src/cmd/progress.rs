//! Progress bars on stderr and warnings printed above them, shared by every long command.

use indicatif::{ProgressBar, ProgressStyle};

/// A progress bar on stderr counting `len` steps named `unit`; a command may add a short
/// message (`set_message`) after the count. Hidden by indicatif when stderr is not a terminal.
pub fn progress_bar(len: usize, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{bar:40}} {{pos}}/{{len}} {unit} {{msg}} [{{elapsed}}<{{eta}}]"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Prints a warning line on stderr above `bar`. `ProgressBar::println` drops the line when the
/// bar is hidden (stderr is not a terminal, as in scripts and CI), so warnings go through
/// `suspend`, which clears a drawn bar and always runs the print.
pub fn warn_above(bar: &ProgressBar, line: &str) {
    bar.suspend(|| eprintln!("{line}"));
}
