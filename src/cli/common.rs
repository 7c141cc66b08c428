//! What the subcommands share: the demo job and the terminal progress bar.

use crate::planner::core::progress::Progress;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// The bundled demo job: `assets/demo/demo.deburr.toml` under the current
/// folder, else under the source tree the binary was built from.
pub fn demo_job() -> PathBuf {
    let rel = Path::new("assets/demo/demo.deburr.toml");
    if rel.is_file() {
        rel.to_path_buf()
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
    }
}

pub(super) fn bar_progress() -> (ProgressBar, Progress) {
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{spinner} {prefix:>8} [{bar:30}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let b = bar.clone();
    let p = Progress::with_sink(move |stage, f, msg| {
        b.set_prefix(stage.name());
        b.set_position((f * 1000.0) as u64);
        b.set_message(msg.to_string());
    });
    (bar, p)
}
