//! Helpers for the tests that run the `deburr` binary.
#![allow(dead_code)]
use std::path::Path;
use std::process::{Command, Output};

pub fn deburr() -> Command {
    Command::new(env!("CARGO_BIN_EXE_deburr"))
}

/// A run's stdout and stderr together.
pub fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr)
}

/// A run folder's `report.json`.
pub fn report(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("report.json")).unwrap()).unwrap()
}

/// The RAPID grammar check (`python3 -m rapidchecker`) passes on `f`.
pub fn rapidcheck(f: &Path) {
    let out = Command::new("python3")
        .args(["-m", "rapidchecker"])
        .arg(f)
        .output()
        .expect("python3 is needed for the RAPID grammar check");
    let t = text(&out);
    assert!(
        !t.contains("No module named rapidchecker"),
        "pip install rapidchecker"
    );
    assert!(
        out.status.success(),
        "{} fails the RAPID grammar check:\n{t}",
        f.display()
    );
}
