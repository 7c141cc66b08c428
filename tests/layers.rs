//! The house's layers (ARCHITECTURE.md): each folder of the crate imports only
//! the folders its row below allows, the stages import only the stages
//! before them, and no planner module is part of an import cycle. The check
//! reads the sources as text: every `crate::planner::…`, `deburr::planner::…`
//! and `crate::{app, render, cli, bench}` path outside comments, and
//! `super::super` (which could climb out of a folder). Unit-test modules
//! (`#[cfg(test)] mod tests`) may use fixtures from above (a generated
//! part) and are left out.

mod common;

use std::collections::{BTreeMap, BTreeSet};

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

/// Every planner path a file names, from the crate root (`crate::` or
/// `deburr::`) or through `super::` (resolved: `super::stream::x` in
/// `planner::io::load` is `planner::io::stream::x`), as its segments after
/// `planner`; brace groups are expanded one level.
fn all_paths(f: &Source) -> Vec<Vec<String>> {
    paths_under(f, "planner")
        .into_iter()
        .map(|p| p[1..].to_vec())
        .filter(|p| !p.is_empty())
        .collect()
}

/// The path (its segments) that `rest` starts with; a brace group is
/// expanded one level (`{a::X, b}` gives `a::X` and `b`).
fn paths_at(rest: &str) -> Vec<Vec<String>> {
    match rest.strip_prefix('{') {
        Some(group) => {
            let end = group.find('}').unwrap_or(group.len());
            group[..end]
                .split(',')
                .map(|item| segments(item.trim()))
                .collect()
        }
        None => vec![segments(rest)],
    }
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

/// A source file made up for a test of the check itself.
fn fake(rel: &str, code: &str) -> Source {
    Source {
        unit: unit_of(rel),
        module: module_of(rel),
        code: code_of(code),
        rel: rel.into(),
    }
}

fn sources() -> Vec<Source> {
    common::source_texts()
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
    cycle_in(files, "planner")
}

/// Every path a file names that lands under module `top` (`planner`,
/// `app`), from the crate root or through `super::`, as its full segments.
fn paths_under(f: &Source, top: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for root in [format!("crate::{top}::"), format!("deburr::{top}::")] {
        let mut rest = f.code.as_str();
        while let Some(i) = rest.find(&root) {
            let before = rest[..i].chars().last();
            rest = &rest[i + root.len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue;
            }
            for tail in paths_at(rest).into_iter().filter(|s| !s.is_empty()) {
                let mut full = vec![top.to_string()];
                full.extend(tail);
                out.push(full);
            }
        }
    }
    let mut parent: Vec<&str> = f.module.split("::").collect();
    parent.pop();
    let mut rest = f.code.as_str();
    while let Some(i) = rest.find("super::") {
        let before = rest[..i].chars().last();
        rest = &rest[i + "super::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        for tail in paths_at(rest).into_iter().filter(|s| !s.is_empty()) {
            let mut full: Vec<String> = parent.iter().map(|s| s.to_string()).collect();
            full.extend(tail);
            if full.first().is_some_and(|s| s == top) && full.len() > 1 {
                out.push(full);
            }
        }
    }
    out
}

/// What a folder's `mod.rs` re-exports: `folder::Name` -> the module it
/// comes from (`pub use deburr_app::{run, DeburrApp}` in `app` maps
/// `app::DeburrApp` to `app::deburr_app`).
fn reexports(files: &[Source]) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for f in files.iter().filter(|f| f.rel.ends_with("mod.rs")) {
        for stmt in f.code.split(';').map(str::trim) {
            let Some(rest) = stmt
                .strip_prefix("pub use ")
                .or_else(|| stmt.strip_prefix("pub(crate) use "))
            else {
                continue;
            };
            let head = segments(rest);
            let Some(module) = head.first() else {
                continue;
            };
            let after = &rest[rest.find("::").map_or(rest.len(), |i| i + 2)..];
            let names = paths_at(
                after.trim_start_matches(|c: char| c.is_alphanumeric() || c == '_' || c == ':'),
            );
            let names: Vec<String> = if after.contains('{') {
                names
                    .into_iter()
                    .filter_map(|n| n.last().cloned())
                    .collect()
            } else {
                head.last().cloned().into_iter().collect()
            };
            for n in names {
                out.insert(
                    format!("{}::{n}", f.module),
                    format!("{}::{module}", f.module),
                );
            }
        }
    }
    out
}

/// The modules under `top` on an import cycle (file level, tests left
/// out), as one cycle's path, or `None`. An import through a folder's
/// `mod.rs` re-export is an edge to the file the name comes from.
fn cycle_in(files: &[Source], top: &str) -> Option<Vec<String>> {
    let under = |m: &str| m == top || m.starts_with(&format!("{top}::"));
    let modules: BTreeSet<String> = files
        .iter()
        .filter(|f| under(&f.module))
        .map(|f| f.module.clone())
        .collect();
    let reexports = reexports(files);
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files.iter().filter(|f| under(&f.module)) {
        let e = edges.entry(f.module.clone()).or_default();
        for segs in paths_under(f, top) {
            // The longest prefix of the path that is a module.
            let mut target = None;
            for n in (1..=segs.len()).rev() {
                let m = segs[..n].join("::");
                if modules.contains(&m) {
                    // A name a folder re-exports: the file it comes from.
                    let through = segs
                        .get(n)
                        .and_then(|name| reexports.get(&format!("{m}::{name}")));
                    target = Some(through.cloned().unwrap_or(m));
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
fn no_import_cycle_among_app_files() {
    // No file under `app/` imports from a file that imports it (the
    // components import the state and the actions, never `DeburrApp`'s
    // file; the routing files extend `DeburrApp` and nothing imports them).
    let files = sources();
    assert!(files.iter().filter(|f| f.unit == "app").count() > 15);
    if let Some(c) = cycle_in(&files, "app") {
        panic!("import cycle: {}", c.join(" -> "));
    }
}

#[test]
fn the_check_sees_an_app_cycle_through_a_reexport() {
    // A panel that imports `DeburrApp` through `app/mod.rs`'s re-export,
    // and the app's file that imports the panel: a cycle.
    let file = fake;
    let files = vec![
        file(
            "app/mod.rs",
            "mod deburr_app;\nmod panel;\npub use deburr_app::{run, DeburrApp};\n",
        ),
        file("app/deburr_app.rs", "use super::panel::Panel;\n"),
        file("app/panel.rs", "use super::DeburrApp;\n"),
    ];
    let c = cycle_in(&files, "app").expect("panel <-> deburr_app is a cycle");
    assert!(c.contains(&"app::panel".to_string()), "{c:?}");
    assert!(c.contains(&"app::deburr_app".to_string()), "{c:?}");
    // Without the panel's import there is none.
    let fixed = vec![
        file(
            "app/mod.rs",
            "mod deburr_app;\nmod panel;\npub use deburr_app::{run, DeburrApp};\n",
        ),
        file("app/deburr_app.rs", "use super::panel::Panel;\n"),
        file("app/panel.rs", "use super::state::Shared;\n"),
    ];
    assert!(cycle_in(&fixed, "app").is_none());
}

#[test]
fn app_mod_rs_only_declares() {
    let files = sources();
    let f = files
        .iter()
        .find(|f| f.rel == "app/mod.rs")
        .expect("app/mod.rs");
    for stmt in f.code.split(';').map(str::trim).filter(|s| !s.is_empty()) {
        let ok = ["pub mod ", "mod ", "pub use "]
            .iter()
            .any(|p| stmt.starts_with(p));
        assert!(ok, "{}: `{stmt}` (mod.rs holds declarations only)", f.rel);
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
    let file = fake;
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
    let file = fake;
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
