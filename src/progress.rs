//! Progress bars and status lines shared by the long-running commands.
//!
//! Every bar joins one process-wide [`MultiProgress`], and every status line the library prints goes
//! through [`status`], which clears the bars, writes the line to stderr and redraws them: a line never
//! lands in the middle of a bar. Bars are hidden when stderr is not a terminal; status lines are not.

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::fmt::Display;
use std::sync::OnceLock;

fn bars() -> &'static MultiProgress {
    static BARS: OnceLock<MultiProgress> = OnceLock::new();
    BARS.get_or_init(MultiProgress::new)
}

pub fn bar(len: u64, message: &'static str) -> ProgressBar {
    let bar = ProgressBar::new(len).with_message(message);
    bar.set_style(
        ProgressStyle::with_template("{msg:>14} [{bar:30}] {pos}/{len} {per_sec} eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bars().add(bar)
}

pub fn spinner(message: &'static str) -> ProgressBar {
    let bar = ProgressBar::new_spinner().with_message(message);
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} {pos} {per_sec}").expect("valid template"),
    );
    bars().add(bar)
}

/// Prints one status line (a warning, a device choice, an epoch's summary) to stderr, above any
/// live progress bar.
pub fn status(line: impl Display) {
    bars().suspend(|| eprintln!("{line}"));
}
