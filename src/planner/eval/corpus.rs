//! The evaluation corpus: parts the planner was not built around, each a
//! CAD file (or a family) with its units, a parting plane where a mould
//! would split it, and optionally the drawing's tolerances. A TOML file of
//! `[[part]]` tables; paths relative to the file.

use super::cases::{CaseResult, CaseSource};
use crate::planner::core::error::{Error, Result};
use crate::planner::io::Units;
use crate::planner::model::method::Method;
use crate::planner::synth::{CadPart, PartKind};
use serde::Deserialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One `[[part]]` of a corpus file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CorpusEntry {
    pub name: String,
    /// A family (`cover`, `flange`) instead of a CAD file.
    #[serde(default)]
    pub family: Option<PartKind>,
    #[serde(default)]
    pub cad: Option<PathBuf>,
    #[serde(default)]
    pub units: Units,
    #[serde(default)]
    pub plane_point_mm: Option<[f64; 3]>,
    #[serde(default)]
    pub plane_normal: Option<[f64; 3]>,
    #[serde(default)]
    pub tolerances: Option<PathBuf>,
    /// Why the plane is there (where a mould would split the part).
    #[serde(default)]
    pub why: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CorpusFile {
    part: Vec<CorpusEntry>,
}

/// The corpus's parts as case sources, paths resolved against the file's
/// folder; every entry checked (a family, or a CAD file that exists with
/// its plane), names unique.
pub fn load(path: &Path) -> Result<Vec<(CaseSource, String)>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let f: CorpusFile =
        toml::from_str(&text).map_err(|e| Error::invalid(format!("{}: {e}", path.display())))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let bad =
        |name: &str, m: &str| Error::invalid(format!("{}: part `{name}`: {m}", path.display()));
    let mut out: Vec<(CaseSource, String)> = Vec::new();
    for e in f.part {
        if out.iter().any(|(s, _)| s.name == e.name) {
            return Err(bad(&e.name, "the name is used twice"));
        }
        let src = match (&e.family, &e.cad) {
            (Some(k), None) => CaseSource {
                name: e.name.clone(),
                part: *k,
                cad: None,
            },
            (None, Some(cad)) => {
                let (Some(pt), Some(n)) = (e.plane_point_mm, e.plane_normal) else {
                    return Err(bad(
                        &e.name,
                        "a CAD part needs plane_point_mm and plane_normal",
                    ));
                };
                let cad = dir.join(cad);
                if !cad.is_file() {
                    return Err(bad(&e.name, &format!("no CAD file at {}", cad.display())));
                }
                CaseSource {
                    name: e.name.clone(),
                    part: PartKind::Cover,
                    cad: Some(CadPart {
                        path: cad,
                        units: e.units,
                        plane_point_mm: pt,
                        plane_normal: n,
                        tolerances: e.tolerances.as_ref().map(|t| dir.join(t)),
                    }),
                }
            }
            _ => return Err(bad(&e.name, "give exactly one of `family` and `cad`")),
        };
        out.push((src, e.why));
    }
    if out.is_empty() {
        return Err(Error::invalid(format!("{}: no [[part]]", path.display())));
    }
    Ok(out)
}

/// One row per part, means over its cases: the pose error, TC-NICP's and
/// rigid's trajectory RMSE, TC-NICP's coverage, how many plans each method
/// had passed, and the checks that refused TC-NICP.
pub fn table(parts: &[(CaseSource, String)], cases: &[CaseResult], failures: &[String]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| part | cases | pose error, mm / ° | TC-NICP RMSE, mm | rigid RMSE, mm | TC-NICP covered within 0.5 mm, % | passed (rigid nicp tcnicp variants hybrid) | TC-NICP right+passed / right refused / wrong refused / wrong exported | TC-NICP refused by |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for (src, _) in parts {
        let cs: Vec<&CaseResult> = cases.iter().filter(|c| c.part == src.name).collect();
        let failed = failures
            .iter()
            .filter(|f| f.starts_with(&format!("{} ", src.name)))
            .count();
        let mean = |f: &dyn Fn(&CaseResult) -> Option<f64>| {
            let v: Vec<f64> = cs.iter().filter_map(|c| f(c)).collect();
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let rmse = |m: &str| mean(&|c| c.get(m).map(|x| x.trajectory_rmse_mm));
        let passed: Vec<String> = Method::ALL
            .iter()
            .map(|m| {
                let n = cs
                    .iter()
                    .filter(|c| c.get(m.name()).is_some_and(|x| x.gate_passed))
                    .count();
                n.to_string()
            })
            .collect();
        let mut refused: Vec<String> = Vec::new();
        for c in &cs {
            if let Some(m) = c.get("tcnicp") {
                for k in m.checks.iter().filter(|k| k.failed()) {
                    if !refused.contains(&k.id) {
                        refused.push(k.id.clone());
                    }
                }
            }
        }
        let n = super::verdict::counts(&cs, "tcnicp");
        let _ = writeln!(
            s,
            "| {} | {}{} | {:.2} / {:.2} | {:.3} | {:.3} | {:.1} | {} | {} / {} / {} / {} | {} |",
            src.name,
            cs.len(),
            if failed > 0 {
                format!(" ({failed} failed)")
            } else {
                String::new()
            },
            mean(&|c| Some(c.pose_error_mm)),
            mean(&|c| Some(c.pose_error_deg)),
            rmse("tcnicp"),
            rmse("rigid"),
            100.0 * mean(&|c| c.get("tcnicp").map(|x| x.coverage)),
            passed.join(" "),
            n[0],
            n[1],
            n[2],
            n[3],
            if refused.is_empty() {
                "-".to_string()
            } else {
                refused.join(", ")
            }
        );
    }
    s
}
