//! Sizes: a stage file composes algorithms (at most 300 code lines), no file
//! holds more than 600, no function is longer than 100 lines. Code lines are
//! the lines with code on them once comments are taken out (doc comments
//! included), before the file's unit-test module.

mod common;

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

#[test]
fn stage_files_files_and_functions_within_their_limits() {
    let over = over_limits(&common::source_texts());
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
