//! The house's layers (ARCHITECTURE.md): each folder of the crate imports only
//! the folders its row below allows, the stages import only the stages
//! before them, and no planner module is part of an import cycle. The check
//! reads the sources as text: every `crate::planner::…`, `deburr::planner::…`
//! and `crate::{app, render, cli, bench}` path outside comments, and
//! `super::super` (which could climb out of a folder). Unit-test modules
//! (`#[cfg(test)] mod tests`) may use fixtures from above (a generated
//! part) and are left out.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The planner's layers, bottom up: each may import the layers before it.
const LAYERS: &[&str] = &[
    "planner/core",
    "planner/geometry",
    "planner/io",
    "planner/model",
    "planner/algorithms",
    "planner/program",
    "planner/stages",
    "planner/pipeline",
    "planner/eval",
];
/// `synth` imports the layers up to this one (it writes parts and jobs; it
/// does not run the pipeline); `eval`, above it, may import it.
const SYNTH_ABOVE: &str = "planner/algorithms";
/// Stands for "any planner unit" in the rows of the crate-level modules.
const PLANNER_ALL_SEP: &str = "planner/*";

/// Which units a unit may import. A unit is a planner folder
/// (`planner/geometry`), a planner file at the top (`planner/pipeline`), or a
/// crate-level module (`cli`, `app`, `render`, `bench`).
fn allowed() -> BTreeMap<&'static str, Vec<&'static str>> {
    let mut rows = BTreeMap::new();
    for (i, unit) in LAYERS.iter().enumerate() {
        rows.insert(*unit, LAYERS[..i].to_vec());
    }
    let synth_top = LAYERS.iter().position(|u| *u == SYNTH_ABOVE).unwrap_or(0);
    rows.insert("planner/synth", LAYERS[..=synth_top].to_vec());
    if let Some(eval) = rows.get_mut("planner/eval") {
        eval.push("planner/synth");
    }
    rows.insert("planner", planner_units());
    rows.insert("cli", vec![PLANNER_ALL_SEP, "bench"]);
    rows.insert("render", vec![PLANNER_ALL_SEP]);
    rows.insert("app", vec![PLANNER_ALL_SEP, "render"]);
    rows.insert("bench", vec![PLANNER_ALL_SEP, "app", "render"]);
    rows.insert("main", vec![PLANNER_ALL_SEP, "cli", "app"]);
    rows.insert("lib", vec![]);
    rows
}

/// Every planner unit (what `planner/mod.rs` declares and re-exports).
fn planner_units() -> Vec<&'static str> {
    let mut all = LAYERS.to_vec();
    all.push("planner/synth");
    all
}

/// The stages in data-flow order: a stage imports only those before it.
const STAGE_ORDER: &[&str] = &[
    "inputs", "prep", "rigid", "segment", "deform", "path", "heights", "feed", "export",
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The unit of a source file (its path below `src`, `/`-separated).
fn unit_of(rel: &str) -> String {
    let parts: Vec<&str> = rel.trim_end_matches(".rs").split('/').collect();
    match parts.as_slice() {
        ["planner", "mod"] => "planner".into(),
        ["planner", top, ..] => format!("planner/{top}"),
        [top, ..] => top.to_string(),
        [] => String::new(),
    }
}

/// The module a source file defines, as a path (`planner::stages::rigid`).
fn module_of(rel: &str) -> String {
    let p = rel.trim_end_matches(".rs").trim_end_matches("/mod");
    p.replace('/', "::")
}

/// The code of a file without comments and without its unit-test module.
fn code_of(text: &str) -> String {
    let mut out = String::new();
    let mut lines = text.lines().peekable();
    while let Some(line) = lines.next() {
        if line.trim() == "#[cfg(test)]"
            && lines
                .peek()
                .is_some_and(|n| n.trim_start().starts_with("mod tests"))
        {
            break;
        }
        out.push_str(line.split("//").next().unwrap_or(""));
        out.push('\n');
    }
    out
}

/// Every `root::planner::a::b…` path in `code` (root `crate` or `deburr`),
/// as its segments after `planner`; brace groups are expanded one level
/// (`planner::{a::X, b}` gives `a::X` and `b`).
fn planner_paths(code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for root in ["crate::planner::", "deburr::planner::"] {
        let mut rest = code;
        while let Some(i) = rest.find(root) {
            let before = rest[..i].chars().last();
            rest = &rest[i + root.len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue;
            }
            if let Some(group) = rest.strip_prefix('{') {
                let end = group.find('}').unwrap_or(group.len());
                for item in group[..end].split(',') {
                    out.push(segments(item.trim()));
                }
            } else {
                out.push(segments(rest));
            }
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// Every `super::…` path in `code` of module `module` (`planner::io::load`),
/// resolved from the crate root: `super::stream::x` in `planner::io::load`
/// is `planner::io::stream::x`. Returned like [`planner_paths`], the
/// segments after `planner`, for the paths that land in the planner.
fn super_paths(code: &str, module: &str) -> Vec<Vec<String>> {
    let parent: Vec<&str> = {
        let mut m: Vec<&str> = module.split("::").collect();
        m.pop();
        m
    };
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("super::") {
        let before = rest[..i].chars().last();
        rest = &rest[i + "super::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        let mut tails = Vec::new();
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                tails.push(segments(item.trim()));
            }
        } else {
            tails.push(segments(rest));
        }
        for tail in tails.into_iter().filter(|s| !s.is_empty()) {
            let mut full: Vec<String> = parent.iter().map(|s| s.to_string()).collect();
            full.extend(tail);
            if full.first().is_some_and(|s| s == "planner") && full.len() > 1 {
                out.push(full[1..].to_vec());
            }
        }
    }
    out
}

/// Every planner path a file names: from the crate root and through `super::`.
fn all_paths(f: &Source) -> Vec<Vec<String>> {
    let mut v = planner_paths(&f.code);
    v.extend(super_paths(&f.code, &f.module));
    v
}

fn segments(s: &str) -> Vec<String> {
    let mut segs = Vec::new();
    let mut rest = s;
    loop {
        let n = rest
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        if n == 0 {
            break;
        }
        segs.push(rest[..n].to_string());
        match rest[n..].strip_prefix("::") {
            Some(r) => rest = r,
            None => break,
        }
    }
    segs
}

/// The unit a planner path lands in (`["stages", "rigid", …]` is
/// `planner/stages`; a root re-export such as `Point3` is `planner`).
fn unit_of_path(segs: &[String]) -> String {
    let first = segs[0].as_str();
    let is_module = first.chars().next().is_some_and(|c| c.is_lowercase());
    if is_module && segs.len() > 1 || planner_units().contains(&format!("planner/{first}").as_str())
    {
        format!("planner/{first}")
    } else {
        "planner".into()
    }
}

struct Source {
    rel: String,
    unit: String,
    module: String,
    code: String,
}

fn sources() -> Vec<Source> {
    source_texts()
        .into_iter()
        .map(|(rel, text)| Source {
            unit: unit_of(&rel),
            module: module_of(&rel),
            code: code_of(&text),
            rel,
        })
        .collect()
}

/// Every import that its unit's row does not allow, as `file: message`.
fn violations(files: &[Source]) -> Vec<String> {
    let allowed = allowed();
    let mut bad = Vec::new();
    for f in files {
        let Some(row) = allowed.get(f.unit.as_str()) else {
            bad.push(format!(
                "{}: unit `{}` has no row in allowed()",
                f.rel, f.unit
            ));
            continue;
        };
        let ok = |to: &str| {
            to == f.unit
                || row.contains(&to)
                || (to.starts_with("planner") && row.contains(&PLANNER_ALL_SEP))
        };
        for segs in all_paths(f) {
            let to = unit_of_path(&segs);
            if !ok(&to) {
                bad.push(format!(
                    "{}: `{}` imports `planner::{}` ({to}), which its layer may not",
                    f.rel,
                    f.unit,
                    segs.join("::")
                ));
            }
            // A stage imports only the stages before it.
            if f.unit == "planner/stages" && segs[0] == "stages" && segs.len() > 1 {
                let me = f.module.split("::").nth(2).unwrap_or("");
                let (a, b) = (
                    STAGE_ORDER.iter().position(|s| *s == me),
                    STAGE_ORDER.iter().position(|s| *s == segs[1]),
                );
                if let (Some(a), Some(b)) = (a, b) {
                    if b >= a && me != segs[1] {
                        bad.push(format!(
                            "{}: stage `{me}` imports stage `{}`, which comes after it",
                            f.rel, segs[1]
                        ));
                    }
                }
            }
        }
        for top in ["app", "render", "cli", "bench"] {
            let pat = format!("crate::{top}");
            let mut rest = f.code.as_str();
            while let Some(i) = rest.find(&pat) {
                let after = rest[i + pat.len()..].chars().next();
                rest = &rest[i + pat.len()..];
                if after.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                    continue;
                }
                if f.unit != top && !ok(top) {
                    bad.push(format!("{}: `{}` imports `{top}`", f.rel, f.unit));
                }
            }
        }
        if f.code.contains("super::super") {
            bad.push(format!(
                "{}: `super::super` climbs out of its folder; name the path from `crate`",
                f.rel
            ));
        }
    }
    bad
}

/// The planner modules on an import cycle (file level, tests left out), as
/// one cycle's path, or `None`.
fn cycle(files: &[Source]) -> Option<Vec<String>> {
    let modules: BTreeSet<String> = files
        .iter()
        .filter(|f| f.unit.starts_with("planner"))
        .map(|f| f.module.clone())
        .collect();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files.iter().filter(|f| f.unit.starts_with("planner")) {
        let e = edges.entry(f.module.clone()).or_default();
        for segs in all_paths(f) {
            // The longest prefix of the path that is a module.
            let mut target = None;
            for n in (1..=segs.len()).rev() {
                let m = format!("planner::{}", segs[..n].join("::"));
                if modules.contains(&m) {
                    target = Some(m);
                    break;
                }
            }
            // A folder's mod.rs only declares and re-exports: an import
            // through it is not an edge to the folder's every file.
            if let Some(t) = target.filter(|t| *t != f.module && !is_folder(files, t)) {
                e.insert(t);
            }
        }
    }
    // Depth-first search with colours.
    fn dfs(
        m: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(m.to_string(), 1);
        stack.push(m.to_string());
        for n in edges.get(m).into_iter().flatten() {
            match state.get(n.as_str()).copied().unwrap_or(0) {
                1 => {
                    let i = stack.iter().position(|s| s == n).unwrap_or(0);
                    let mut c = stack[i..].to_vec();
                    c.push(n.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = dfs(n, edges, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(m.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for m in edges.keys() {
        if state.get(m.as_str()).copied().unwrap_or(0) == 0 {
            if let Some(c) = dfs(m, &edges, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

/// Whether module `m` is a folder (has a `mod.rs`).
fn is_folder(files: &[Source], m: &str) -> bool {
    files
        .iter()
        .any(|f| f.module == m && f.rel.ends_with("mod.rs"))
}

#[test]
fn every_folder_imports_only_the_layers_below() {
    let files = sources();
    assert!(files.len() > 50, "{} files", files.len());
    let bad = violations(&files);
    assert!(
        bad.is_empty(),
        "{} upward imports:\n{}",
        bad.len(),
        bad.join("\n")
    );
}

#[test]
fn no_import_cycle_among_planner_modules() {
    let files = sources();
    if let Some(c) = cycle(&files) {
        panic!("import cycle: {}", c.join(" -> "));
    }
}

#[test]
fn planner_mod_rs_files_only_declare() {
    // A planner folder's mod.rs holds its doc, `mod` lines and re-exports
    // only.
    let files = sources();
    let folders: Vec<&Source> = files
        .iter()
        .filter(|f| f.unit.starts_with("planner") && f.rel.ends_with("mod.rs"))
        .collect();
    assert!(folders.len() >= 8, "{} planner folders", folders.len());
    for f in folders {
        for stmt in f.code.split(';').map(str::trim).filter(|s| !s.is_empty()) {
            let ok = [
                "pub mod ",
                "mod ",
                "pub use ",
                "pub(crate) use ",
                "#[cfg",
                "#![",
            ]
            .iter()
            .any(|p| stmt.starts_with(p));
            assert!(ok, "{}: `{stmt}` (mod.rs holds declarations only)", f.rel);
        }
    }
}

#[test]
fn the_check_sees_an_upward_import() {
    // A geometry file that imports a stage, a stage that imports a later
    // stage, and two modules that import each other: all three found.
    let file = |rel: &str, code: &str| Source {
        unit: unit_of(rel),
        module: module_of(rel),
        code: code_of(code),
        rel: rel.into(),
    };
    let files = vec![
        file(
            "planner/geometry/cloud.rs",
            "use crate::planner::stages::rigid::RigidOutput;\n",
        ),
        file(
            "planner/stages/rigid.rs",
            "use crate::planner::stages::path::PathOutput;\n",
        ),
        file(
            "planner/stages/path.rs",
            "use crate::planner::{core::Progress, stages::rigid::RigidOutput};\n",
        ),
        file(
            "planner/core/rng.rs",
            "// crate::planner::stages in a comment is fine\n#[cfg(test)]\nmod tests {\n use crate::planner::synth::x;\n}\n",
        ),
    ];
    let bad = violations(&files);
    assert_eq!(bad.len(), 2, "{bad:#?}");
    assert!(bad[0].contains("geometry") && bad[0].contains("stages::rigid"));
    assert!(bad[1].contains("stage `rigid` imports stage `path`"));
    let c = cycle(&files).expect("rigid <-> path is a cycle");
    assert!(c.contains(&"planner::stages::rigid".to_string()), "{c:?}");
}

#[test]
fn the_check_follows_super_paths() {
    // Two io files that import each other through `super::` (the
    // `io::load` <-> `io::stream` cycle this check once missed), and a
    // stage that reaches a later stage through `super::`.
    let file = |rel: &str, code: &str| Source {
        unit: unit_of(rel),
        module: module_of(rel),
        code: code_of(code),
        rel: rel.into(),
    };
    let files = vec![
        file("planner/io/mod.rs", "mod load;\nmod stream;\n"),
        file(
            "planner/io/load.rs",
            "use super::stream::info_streamed;\nuse super::{Format, Units};\n",
        ),
        file(
            "planner/io/stream.rs",
            "use super::load::{regular_file_len, FileInfo};\n",
        ),
        file("planner/stages/rigid.rs", "use super::path::PathOutput;\n"),
        file("planner/stages/path.rs", "pub struct PathOutput;\n"),
    ];
    let c = cycle(&files).expect("load <-> stream through super:: is a cycle");
    assert!(c.contains(&"planner::io::load".to_string()), "{c:?}");
    assert!(c.contains(&"planner::io::stream".to_string()), "{c:?}");
    let bad = violations(&files);
    assert!(
        bad.iter()
            .any(|b| b.contains("stage `rigid` imports stage `path`")),
        "{bad:#?}"
    );
}

// ---------------------------------------------------------------------------
// Sizes: a stage file composes algorithms (at most 300 code lines), no file
// holds more than 600, no function is longer than 100 lines. Code lines are
// the lines with code on them once comments are taken out (doc comments
// included), before the file's unit-test module.

/// The limits ARCHITECTURE.md states.
const STAGE_FILE_LINES: usize = 300;
const FILE_LINES: usize = 600;
const FUNCTION_LINES: usize = 100;

/// Files and functions allowed over their limit for now, each with the
/// size it may not exceed (empty since issue 35: a new entry needs a
/// reason in its commit). An entry that is no longer over its limit fails
/// the test too: take it off.
const OVER_LIMIT: &[(&str, usize)] = &[];

/// `text` with every comment, string and character literal blanked out
/// (their characters replaced by `x`, quotes and newlines kept), so braces
/// and `fn` in them are not code.
fn skeleton(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let blank = |ch: char| if ch == '\n' { '\n' } else { 'x' };
    let at = |j: usize| c.get(j).copied().unwrap_or('\0');
    while i < c.len() {
        if c[i] == '/' && at(i + 1) == '/' {
            while i < c.len() && c[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c[i] == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && at(i + 1) == '*' {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if c[i] == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(if c[i] == '\n' { '\n' } else { ' ' });
                    i += 1;
                }
            }
        } else if c[i] == 'r'
            && (at(i + 1) == '"' || at(i + 1) == '#')
            && !c[..i]
                .last()
                .is_some_and(|p| p.is_alphanumeric() || *p == '_')
        {
            // A raw string r"…" or r#"…"#.
            let mut hashes = 0;
            while at(i + 1 + hashes) == '#' {
                hashes += 1;
            }
            if at(i + 1 + hashes) != '"' {
                out.push(c[i]);
                i += 1;
                continue;
            }
            out.push('"');
            i += 2 + hashes;
            while i < c.len() {
                if c[i] == '"' && (0..hashes).all(|k| at(i + 1 + k) == '#') {
                    out.push('"');
                    i += 1 + hashes;
                    break;
                }
                out.push(blank(c[i]));
                i += 1;
            }
        } else if c[i] == '"' {
            out.push('"');
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    out.push('x');
                    i += 1;
                }
                if i < c.len() {
                    out.push(blank(c[i]));
                    i += 1;
                }
            }
            out.push('"');
            i += 1;
        } else if c[i] == '\'' && (at(i + 2) == '\'' || (at(i + 1) == '\\' && at(i + 1) != '\0')) {
            // A character literal ('x', '\n', '\u{..}'); a lifetime is left.
            out.push('\'');
            i += 1;
            while i < c.len() && c[i] != '\'' {
                if c[i] == '\\' {
                    out.push('x');
                    i += 1;
                }
                out.push('x');
                i += 1;
            }
            out.push('\'');
            i += 1;
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// The lines of a file's skeleton before its unit-test module.
fn body_lines(text: &str) -> Vec<String> {
    let sk = skeleton(text);
    let lines: Vec<&str> = sk.lines().collect();
    let end = (0..lines.len())
        .find(|&i| {
            lines[i].trim() == "#[cfg(test)]"
                && lines
                    .get(i + 1)
                    .is_some_and(|n| n.trim_start().starts_with("mod tests"))
        })
        .unwrap_or(lines.len());
    lines[..end].iter().map(|l| l.to_string()).collect()
}

fn code_lines(text: &str) -> usize {
    body_lines(text)
        .iter()
        .filter(|l| !l.trim().is_empty())
        .count()
}

/// Each function with a body: its name, first line (1-based) and length in
/// lines (from `fn` to its closing brace).
fn functions(text: &str) -> Vec<(String, usize, usize)> {
    let lines = body_lines(text);
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let words: Vec<&str> = l
            .split(|c: char| !(c.is_alphanumeric() || c == '_'))
            .filter(|w| !w.is_empty())
            .collect();
        let Some(k) = words.iter().position(|w| *w == "fn") else {
            continue;
        };
        // `fn` as a keyword: first on the line after visibility and
        // qualifiers (not a `fn(...)` pointer type).
        let lead_ok = words[..k].iter().all(|w| {
            [
                "pub", "crate", "super", "in", "self", "const", "async", "unsafe", "extern",
            ]
            .contains(w)
        });
        let Some(name) = words.get(k + 1) else {
            continue;
        };
        if !lead_ok || !l.trim_start().starts_with(['p', 'f', 'c', 'a', 'u', 'e']) {
            continue;
        }
        // From the signature to the matching brace; a `;` first is a
        // declaration without a body.
        // (`;` inside the signature's brackets, `[u32; 2]`, is not the end.)
        let (mut depth, mut brackets, mut opened, mut end) = (0i64, 0i64, false, None);
        'scan: for (j, lj) in lines.iter().enumerate().skip(i) {
            for ch in lj.chars() {
                match ch {
                    '(' | '[' => brackets += 1,
                    ')' | ']' => brackets -= 1,
                    '{' => {
                        depth += 1;
                        opened = true;
                    }
                    '}' => {
                        depth -= 1;
                        if opened && depth == 0 {
                            end = Some(j);
                            break 'scan;
                        }
                    }
                    ';' if !opened && depth == 0 && brackets == 0 => break 'scan,
                    _ => {}
                }
            }
        }
        if let Some(e) = end {
            out.push((name.to_string(), i + 1, e - i + 1));
        }
    }
    out
}

/// Every file and function over its limit, as (`file` or `file::fn`, size,
/// limit).
fn over_limits(files: &[(String, String)]) -> Vec<(String, usize, usize)> {
    let mut out = Vec::new();
    for (rel, text) in files {
        let n = code_lines(text);
        let limit = if rel.starts_with("planner/stages/") {
            STAGE_FILE_LINES
        } else {
            FILE_LINES
        };
        if n > limit {
            out.push((rel.clone(), n, limit));
        }
        for (name, _, len) in functions(text) {
            if len > FUNCTION_LINES {
                out.push((format!("{rel}::{name}"), len, FUNCTION_LINES));
            }
        }
    }
    out
}

fn source_texts() -> Vec<(String, String)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    files
        .iter()
        .map(|p| {
            let rel = p
                .strip_prefix(&src)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            (rel, std::fs::read_to_string(p).unwrap())
        })
        .collect()
}

#[test]
fn stage_files_files_and_functions_within_their_limits() {
    let over = over_limits(&source_texts());
    let mut bad = Vec::new();
    for (what, n, limit) in &over {
        match OVER_LIMIT.iter().find(|(w, _)| w == what) {
            Some((_, allowed)) if n <= allowed => {}
            Some((_, allowed)) => bad.push(format!(
                "{what}: {n} lines, more than the {allowed} it is allowed while over the limit of {limit}"
            )),
            None => bad.push(format!("{what}: {n} lines (limit {limit})")),
        }
    }
    for (what, _) in OVER_LIMIT {
        if !over.iter().any(|(w, ..)| w == what) {
            bad.push(format!(
                "{what} is within its limit now: take it off OVER_LIMIT"
            ));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn the_size_check_sees_a_long_function_and_a_fat_stage() {
    let long_fn = format!(
        "/// doc\npub fn long() -> u32 {{\n    let s = \"}} {{ fn not_a_function() {{\";\n{}    0\n}}\n\nfn short() {{}}\n",
        "    let _x = 1;\n".repeat(98)
    );
    assert_eq!(functions(&long_fn)[0], ("long".into(), 2, 102));
    let decl = "pub fn f(x: [u32; 2]) -> u32 {\n    x[0]\n}\ntrait T {\n    fn g(&self);\n}\n";
    assert_eq!(functions(decl), [("f".into(), 1, 3)]);
    assert_eq!(functions(&long_fn)[1], ("short".into(), 105, 1));
    let stage = format!(
        "//! A stage.\n// comment\n\n{}#[cfg(test)]\nmod tests {{\n{}}}\n",
        "const A: u8 = 0;\n".repeat(301),
        "const B: u8 = 0;\n".repeat(400)
    );
    assert_eq!(code_lines(&stage), 301);
    let over = over_limits(&[
        ("planner/stages/fat.rs".into(), stage.clone()),
        ("planner/algorithms/fine.rs".into(), stage),
        ("app/x.rs".into(), long_fn),
    ]);
    let names: Vec<&str> = over.iter().map(|(w, ..)| w.as_str()).collect();
    assert_eq!(
        names,
        ["planner/stages/fat.rs", "app/x.rs::long"],
        "{over:?}"
    );
}
