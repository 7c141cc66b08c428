//! `deburr info`: what a mesh or cloud file holds.

use crate::planner::io::{self, Units};
use anyhow::Result;
use std::path::PathBuf;

pub fn info(files: &[PathBuf], units: Units, json: bool) -> Result<bool> {
    let mut ok = true;
    let mut all = Vec::new();
    for f in files {
        match io::info(f, units) {
            Ok(i) => {
                if json {
                    all.push(serde_json::to_value(&i)?);
                } else {
                    println!("{}", f.display());
                    println!("  format    {}", i.format);
                    println!("  points    {}", i.points);
                    if i.triangles > 0 {
                        println!("  triangles {}", i.triangles);
                    }
                    println!(
                        "  normals   {}   colours {}",
                        if i.has_normals { "yes" } else { "no" },
                        if i.has_colors { "yes" } else { "no" }
                    );
                    println!("  units     {} ({})", i.units, i.units_note);
                    println!(
                        "  size      {:.3} x {:.3} x {:.3} mm",
                        i.extent_mm[0], i.extent_mm[1], i.extent_mm[2]
                    );
                    println!(
                        "  bbox      [{:.3}, {:.3}, {:.3}] .. [{:.3}, {:.3}, {:.3}] mm",
                        i.min_mm[0],
                        i.min_mm[1],
                        i.min_mm[2],
                        i.max_mm[0],
                        i.max_mm[1],
                        i.max_mm[2]
                    );
                    if let Some(a) = i.area_mm2 {
                        println!("  area      {a:.1} mm²");
                    }
                    for n in &i.notes {
                        println!("  note      {n}");
                    }
                }
            }
            Err(e) => {
                ok = false;
                eprintln!("error: {e}");
            }
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&all)?);
    }
    Ok(ok)
}
