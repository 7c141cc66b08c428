//! The command line and its output folder: a Ctrl-C leaves none behind,
//! a mount point receives the run in place (issue 36).

use std::process::Command;

fn deburr() -> Command {
    Command::new(env!("CARGO_BIN_EXE_deburr"))
}

/// One Ctrl-C ends `plan` as an interrupted command (exit 130), with one
/// message whenever it comes, and leaves no output folder (issue 36: it
/// exited 1, saying "cancelled" or "interrupted" depending on timing).
#[cfg(unix)]
#[test]
fn ctrl_c_exits_130_and_leaves_the_folder_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    // Early (the inputs read) and in the middle (the part located): at a
    // stage's line, not after a fixed delay, which a fast machine outruns
    // (the demo plans in 2 s).
    for after in ["inputs  done", "rigid  done"] {
        use std::io::{BufRead, Read};
        let out = dir
            .path()
            .join(format!("out_{}", after.split(' ').next().unwrap()));
        let mut child = deburr()
            .arg("plan")
            .arg("--out")
            .arg(&out)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        while stdout.read_line(&mut line).unwrap() > 0 && !line.contains(after) {
            line.clear();
        }
        assert!(line.contains(after), "no '{after}' line");
        // SAFETY: kill(2) on our own child's pid, with a valid signal.
        unsafe {
            libc::kill(child.id() as i32, libc::SIGINT);
        }
        let mut rest = String::new();
        stdout.read_to_string(&mut rest).unwrap();
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(130), "after '{after}': {err}");
        assert!(
            err.contains("interrupted: the output folder") && err.contains(&*out.to_string_lossy()),
            "after '{after}': {err}"
        );
        assert!(!out.exists());
    }
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().collect();
    assert!(left.is_empty(), "{left:?}");
}

/// A mount point as the output folder (a USB stick, a share, a container
/// volume) receives the run in place, file by file, and keeps the user's
/// files; a read-only mount is refused before any work. Before (issue 36):
/// the run printed "wrote program.mod…" and then failed with "Device or
/// resource busy"; later it was refused as a mount point. Runs where a
/// private mount namespace can be made (`unshare -rm`).
#[cfg(target_os = "linux")]
#[test]
fn a_mount_point_receives_the_run_in_place() {
    let dir = tempfile::tempdir().unwrap();
    let (d, r) = (dir.path().join("usb"), dir.path().join("ro"));
    std::fs::create_dir(&d).unwrap();
    std::fs::create_dir(&r).unwrap();
    let script = r#"set -e
mount -t tmpfs tmpfs "$D"
echo mine > "$D/notes.txt"; mkdir "$D/.git"; echo ref > "$D/.git/HEAD"
"$BIN" plan --out "$D" > /dev/null
sha256sum "$D/program.mod" > "$T/first"
"$BIN" plan --out "$D" > /dev/null
echo "listing: $(ls -A "$D" | tr '\n' ' ')"
echo "notes: $(cat "$D/notes.txt") $(cat "$D/.git/HEAD")"
mount -t tmpfs -o ro tmpfs "$R"
if "$BIN" plan --out "$R" 2> "$T/err"; then echo "ro: accepted"; fi
echo "ro: $(cat "$T/err")"
echo "ro listing: $(ls -A "$R" | tr '\n' ' ')"
"#;
    let probe = Command::new("unshare").args(["-rm", "true"]).status();
    if !probe.is_ok_and(|s| s.success()) {
        eprintln!("skipped: no private mount namespace here (unshare -rm)");
        return;
    }
    let o = Command::new("unshare")
        .args(["-rm", "sh", "-c", script])
        .env("BIN", env!("CARGO_BIN_EXE_deburr"))
        .env("D", &d)
        .env("R", &r)
        .env("T", dir.path())
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{out}\n{err}");
    let listing = out.lines().find(|l| l.starts_with("listing:")).unwrap();
    for name in [
        "program.mod",
        "run.json",
        "report.json",
        "notes.txt",
        ".git",
    ] {
        assert!(listing.split(' ').any(|n| n == name), "{listing}");
    }
    assert!(!listing.contains(".deburr-"), "{listing}");
    assert!(out.contains("notes: mine ref"), "{out}");
    assert!(
        out.contains("ro: error: output folder") && out.contains("read-only file system"),
        "{out}"
    );
    assert!(
        out.contains("ro listing: \n") || out.ends_with("ro listing: \n"),
        "{out}"
    );
}
