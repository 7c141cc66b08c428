//! A corpus of broken files made by mutating good ones: truncated at many
//! offsets, bytes flipped, header counts inflated. Every reader must answer
//! with an error naming the file, never panic, never allocate from a count.

mod common;
use deburr::planner::core::rng::Rng;
use deburr::planner::io::{self, Format, Units};
use deburr::planner::{Point3, PointCloud, TriMesh};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

fn small_mesh() -> TriMesh {
    let s = deburr::planner::synth::shapes::shape(deburr::planner::synth::PartKind::Flange);
    deburr::planner::synth::shapes::build_mesh(&s, 12.0).unwrap()
}

fn small_cloud() -> PointCloud {
    let mut c = small_mesh().sample_uniform(200, 3).unwrap();
    c.colors = Some((0..200).map(|i| [i as u8, 7, 9]).collect());
    c.views = Some((0..200).map(|i| i % 2).collect());
    c
}

/// (name, bytes, format, has counts: every strict truncation must fail)
fn corpus() -> Vec<(String, Vec<u8>, Format, bool)> {
    let dir = tempfile::tempdir().unwrap();
    let mut out = Vec::new();
    let mesh = small_mesh();
    let cloud = small_cloud();
    let mut add = |name: &str, f: Format, counted: bool, write: &dyn Fn(&Path)| {
        let p = dir.path().join(name);
        write(&p);
        out.push((name.to_string(), std::fs::read(&p).unwrap(), f, counted));
    };
    add("cloud.ply", Format::Ply, true, &|p| {
        io::write_cloud_ply(p, &cloud).unwrap()
    });
    add("mesh.ply", Format::Ply, true, &|p| {
        io::write_mesh_ply(p, &mesh).unwrap()
    });
    add("mesh.stl", Format::Stl, true, &|p| {
        io::write_mesh_stl(p, &mesh).unwrap()
    });
    add("cloud.csv", Format::Xyz, false, &|p| {
        io::write_cloud_csv(p, &cloud).unwrap()
    });
    add("cloud.e57", Format::E57, true, &|p| {
        io::write_cloud_e57(p, &cloud).unwrap()
    });
    // Ascii PLY (mesh) and big-endian binary PLY, written here by hand.
    let mut a = format!(
        "ply\nformat ascii 1.0\ncomment x\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.vertices.len(),
        mesh.triangles.len()
    );
    for v in &mesh.vertices {
        a += &format!("{} {} {}\n", v.x, v.y, v.z);
    }
    for t in &mesh.triangles {
        a += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
    }
    out.push(("ascii.ply".into(), a.into_bytes(), Format::Ply, true));
    let mut be = format!("ply\nformat binary_big_endian 1.0\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nend_header\n", cloud.len()).into_bytes();
    for p in &cloud.points {
        for v in [p.x, p.y, p.z] {
            be.extend_from_slice(&v.to_be_bytes());
        }
    }
    out.push(("be.ply".into(), be, Format::Ply, true));
    // Ascii STL with two solids, PCD ascii and binary, OBJ.
    let mut stl = String::new();
    for s in 0..2 {
        stl += &format!("solid part{s}\n");
        for t in mesh.triangles.iter().skip(s * 10).take(10) {
            stl += "facet normal 0 0 1\n outer loop\n";
            for &i in t {
                let v = mesh.vertices[i as usize];
                stl += &format!("  vertex {} {} {}\n", v.x, v.y, v.z);
            }
            stl += " endloop\nendfacet\n";
        }
        stl += &format!("endsolid part{s}\n");
    }
    out.push(("ascii.stl".into(), stl.into_bytes(), Format::Stl, false));
    let mut pcd = format!("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA ascii\n", n = cloud.len());
    for p in &cloud.points {
        pcd += &format!("{} {} {}\n", p.x, p.y, p.z);
    }
    out.push(("ascii.pcd".into(), pcd.into_bytes(), Format::Pcd, true));
    let mut pcdb = format!("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA binary\n", n = cloud.len()).into_bytes();
    for p in &cloud.points {
        for v in [p.x, p.y, p.z] {
            pcdb.extend_from_slice(&(v as f32).to_le_bytes());
        }
    }
    out.push(("binary.pcd".into(), pcdb, Format::Pcd, true));
    let mut obj = String::new();
    for v in &mesh.vertices {
        obj += &format!("v {} {} {}\n", v.x, v.y, v.z);
    }
    for t in &mesh.triangles {
        obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    out.push(("mesh.obj".into(), obj.into_bytes(), Format::Obj, false));
    // A real file too: PCL's bunny (ascii PCD with normals).
    out.push((
        "bun0.pcd".into(),
        std::fs::read(common::data("scans/pcl/bun0.pcd")).unwrap(),
        Format::Pcd,
        true,
    ));
    out
}

fn parse(name: &str, bytes: &[u8], f: Format) -> Result<Result<usize, String>, String> {
    let path = Path::new(name);
    catch_unwind(AssertUnwindSafe(|| {
        io::parse_raw(path, bytes, f)
            .map(|r| r.cloud.len())
            .map_err(|e| e.to_string())
    }))
    .map_err(|_| format!("{name}: PANIC"))
}

/// What the cargo-fuzz `load` target does with an input (its first byte
/// picks the unit and the name): Err only on a panic.
fn parse_loaded(data: &[u8]) -> Result<(), String> {
    catch_unwind(AssertUnwindSafe(|| {
        let (units, name) = match data.first().copied().unwrap_or(0) % 4 {
            0 => (Units::Auto, "fuzz.xyz"),
            1 => (Units::M, "fuzz.stl"),
            2 => (Units::In, "fuzz.ply"),
            _ => (Units::Mm, "fuzz.pcd"),
        };
        let rest = data.get(1..).unwrap_or(&[]);
        let _ = io::cloud_from_bytes(Path::new(name), rest, units);
        let _ = io::mesh_from_bytes(Path::new(name), rest, units);
    }))
    .map_err(|_| "PANIC in the whole load".to_string())
}

/// The streamed reader on bytes in memory, made to stream whatever it can:
/// Err only on a panic.
fn parse_streamed(name: &str, bytes: &[u8]) -> Result<(), String> {
    use deburr::planner::core::progress::Progress;
    catch_unwind(AssertUnwindSafe(|| {
        let _ = io::stream_cloud_from(
            Path::new(name),
            std::io::Cursor::new(bytes),
            bytes.len() as u64,
            Units::Auto,
            0,
            &Progress::none(),
        );
    }))
    .map_err(|_| format!("{name}: PANIC in the streamed reader"))
}

#[test]
fn good_files_parse() {
    for (name, bytes, f, _) in corpus() {
        let n = parse(&name, &bytes, f)
            .unwrap()
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(n > 0, "{name}");
    }
}

#[test]
fn truncations_are_errors_not_panics() {
    for (name, bytes, f, counted) in corpus() {
        let len = bytes.len();
        let mut cuts: Vec<usize> = (0..len).step_by((len / 150).max(1)).collect();
        cuts.extend((0..200.min(len)).step_by(3)); // the header, densely
        cuts.extend([len - 1, len.saturating_sub(2), len.saturating_sub(5)]);
        for cut in cuts {
            let r = parse(&name, &bytes[..cut], f).unwrap();
            if counted && cut + 12 < len {
                // A text file cut inside its last number can still be whole.
                let e = r
                    .err()
                    .unwrap_or_else(|| panic!("{name} cut at {cut} of {len} parsed"));
                assert!(e.contains(&name), "error does not name the file: {e}");
            }
        }
        assert!(
            parse(&name, &[], f).unwrap().is_err(),
            "{name}: empty input must be an error"
        );
    }
}

#[test]
fn flipped_bytes_never_panic() {
    let mut rng = Rng::new(99);
    for (name, bytes, f, _) in corpus() {
        for _ in 0..150 {
            let mut b = bytes.clone();
            for _ in 0..1 + rng.below(4) {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
            let _ = parse(&name, &b, f).unwrap();
        }
    }
}

#[test]
fn inflated_counts_are_refused_before_allocating() {
    let huge = "4000000000";
    for (name, bytes, f, _) in corpus() {
        let text = String::from_utf8_lossy(&bytes).into_owned();
        let mut variants: Vec<Vec<u8>> = Vec::new();
        for key in ["element vertex ", "element face ", "POINTS ", "WIDTH "] {
            if let Some(i) = text.find(key) {
                let start = i + key.len();
                let end = start + text[start..].find('\n').unwrap();
                let mut b = bytes[..start].to_vec();
                b.extend_from_slice(huge.as_bytes());
                b.extend_from_slice(&bytes[end..]);
                variants.push(b);
            }
        }
        if name == "mesh.stl" {
            let mut b = bytes.clone();
            b[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
            variants.push(b);
        }
        for b in variants {
            let e = parse(&name, &b, f)
                .unwrap()
                .expect_err(&format!("{name} with an inflated count parsed"));
            assert!(e.contains(&name), "{e}");
        }
    }
}

#[test]
fn bad_values_are_named_with_their_place() {
    let cases: Vec<(&str, &str, Format, &str)> = vec![
        ("nan.xyz", "1 2 3\n4 nan 6\n", Format::Xyz, "line 2"),
        ("inf.xyz", "1 2 3\n4 5 inf\n", Format::Xyz, "line 2"),
        ("ragged.csv", "x,y,z\n1,2,3\n4,5\n", Format::Xyz, "line 3"),
        ("word.xyz", "1 2 3\n4 five 6\n", Format::Xyz, "line 2"),
        ("face.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", Format::Ply, "indexes vertex 7"),
        ("nan.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 nan 0\n", Format::Ply, "line 9"),
        ("facet.stl", "solid a\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid a\n", Format::Stl, "line 2"),
        ("obj.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", Format::Obj, "obj.obj"),
        ("fields.pcd", "VERSION 0.7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nPOINTS 1\nDATA ascii\n1 2\n", Format::Pcd, "x, y or z"),
        ("blank.xyz", "# only a comment\n", Format::Xyz, "no points"),
    ];
    for (name, text, f, expect) in cases {
        let e = parse(name, text.as_bytes(), f).unwrap().expect_err(name);
        assert!(
            e.contains(name) && e.contains(expect),
            "{name}: `{e}` should mention `{expect}`"
        );
    }
    // PCL's NaN "no return" points are dropped, partial NaN is an error.
    let pcd = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 3\nDATA ascii\n1 2 3\nnan nan nan\n4 5 6\n";
    assert_eq!(
        parse("o.pcd", pcd.as_bytes(), Format::Pcd)
            .unwrap()
            .unwrap(),
        2
    );
    let bad = pcd.replace("nan nan nan", "nan 1 2");
    assert!(parse("o.pcd", bad.as_bytes(), Format::Pcd)
        .unwrap()
        .unwrap_err()
        .contains("line 9"));
}

#[test]
fn files_on_disk_unknown_missing_and_empty() {
    let dir = tempfile::tempdir().unwrap();
    let e = dir.path().join("empty.ply");
    std::fs::write(&e, b"").unwrap();
    assert!(io::load_cloud(&e, Units::Mm)
        .unwrap_err()
        .to_string()
        .contains("empty"));
    let u = dir.path().join("part.step");
    std::fs::write(&u, b"ISO-10303-21;").unwrap();
    assert!(io::load_mesh(&u, Units::Mm)
        .unwrap_err()
        .to_string()
        .contains("unknown file format"));
    let m = dir.path().join("missing.stl");
    assert!(io::load_mesh(&m, Units::Mm)
        .unwrap_err()
        .to_string()
        .contains("missing.stl"));
    // A cloud where a mesh is needed.
    let c = dir.path().join("c.ply");
    io::write_cloud_ply(&c, &PointCloud::from_points(vec![Point3::origin(); 3])).unwrap();
    assert!(io::load_mesh(&c, Units::Mm)
        .unwrap_err()
        .to_string()
        .contains("no faces"));
}

/// Every PCD field size and type (issue 25): a binary or ascii PCD with an
/// extra field and an `rgb` field of each TYPE and SIZE reads or is refused
/// with a message naming the field, never panics (a SIZE 1 or 2 `rgb`
/// panicked the binary reader).
#[test]
fn every_pcd_field_size_and_type_reads_or_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let mut refused = 0;
    for data in ["binary", "ascii"] {
        for name in ["rgb", "intensity"] {
            for ty in ['F', 'I', 'U'] {
                for size in [1usize, 2, 4, 8] {
                    let n = 3;
                    let header = format!(
                        "VERSION .7\nFIELDS x y z {name}\nSIZE 4 4 4 {size}\nTYPE F F F {ty}\nCOUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
                    );
                    let mut bytes = header.into_bytes();
                    for k in 0..n {
                        if data == "binary" {
                            for v in [k as f32, 1.0, 2.0] {
                                bytes.extend_from_slice(&v.to_le_bytes());
                            }
                            bytes.extend(std::iter::repeat_n(0x41u8, size));
                        } else {
                            bytes.extend_from_slice(format!("{k} 1 2 7\n").as_bytes());
                        }
                    }
                    let p = dir.path().join(format!("{data}_{name}_{ty}{size}.pcd"));
                    std::fs::write(&p, &bytes).unwrap();
                    match deburr::planner::io::load_cloud(&p, deburr::planner::io::Units::Mm) {
                        Ok(c) => assert_eq!(c.data.len(), n, "{}", p.display()),
                        Err(e) => {
                            let m = e.to_string();
                            assert!(
                                m.contains(name) && m.contains(&format!("{}", p.display())),
                                "{m}"
                            );
                            refused += 1;
                        }
                    }
                }
            }
        }
    }
    // The unsupported ones: F of 1 or 2 bytes, and rgb not of 4 bytes.
    assert!(refused > 0);
}

/// Special files (issue 25): a FIFO (which blocked the reader forever) and
/// an endless device (read up to 2 GB) are refused at once, naming the file.
#[cfg(unix)]
#[test]
fn fifos_and_devices_are_refused_not_read() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("scan.ply");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    let mut files = vec![std::path::PathBuf::from("/dev/zero")];
    if made.is_ok_and(|s| s.success()) {
        files.push(fifo);
    }
    for f in files {
        let (tx, rx) = std::sync::mpsc::channel();
        let g = f.clone();
        std::thread::spawn(move || {
            let r = deburr::planner::io::load_cloud(&g, deburr::planner::io::Units::Mm).map(|_| ());
            let _ = tx.send(r.map_err(|e| e.to_string()));
        });
        let r = rx
            .recv_timeout(std::time::Duration::from_secs(20))
            .unwrap_or_else(|_| panic!("{} hung the reader", f.display()));
        let e = r.expect_err("a special file is not read");
        assert!(
            e.contains(&f.display().to_string()) && e.contains("not a regular file"),
            "{e}"
        );
    }
}

/// The real files the mutation fuzzer starts from (the smaller shared
/// ones, each format) and the formats to read them as.
fn fuzz_seeds() -> Vec<(String, Vec<u8>, Format)> {
    let mut seeds: Vec<(String, Vec<u8>, Format)> =
        corpus().into_iter().map(|(n, b, f, _)| (n, b, f)).collect();
    for (rel, f) in [
        ("cad_scan_pairs/weld_shape1/shape1_cad.ply", Format::Ply),
        (
            "cad_scan_pairs/weld_shape2/shape2_45deg_filtered_scan.pcd",
            Format::Pcd,
        ),
        ("scans/pcl/bun4.pcd", Format::Pcd),
        ("cad/trimesh_fandisk.obj", Format::Obj),
        ("cad/trimesh_featuretype.STL", Format::Stl),
        ("cad/trimesh_octagonal_pocket.stl", Format::Stl),
    ] {
        let mut b = std::fs::read(common::data(rel)).unwrap();
        // Large seeds cut to their first 200 kB (headers and the first
        // records are where the readers decide).
        b.truncate(200_000);
        seeds.push((rel.to_string(), b, f));
    }
    seeds
}

/// One mutation of `b`: flip bits, set interesting bytes, delete, repeat
/// or insert a chunk, truncate, splice another seed in, or (in text)
/// replace a number by an awkward one.
fn mutate(b: &mut Vec<u8>, other: &[u8], rng: &mut Rng) {
    const NUMBERS: [&str; 8] = [
        "1e308",
        "-1",
        "nan",
        "inf",
        "99999999999",
        "0",
        "-2147483649",
        "1e-320",
    ];
    const BYTES: [u8; 8] = [0, 0xff, 0x7f, 0x80, b'\n', b' ', b'-', b'9'];
    if b.is_empty() {
        b.push(BYTES[rng.below(BYTES.len())]);
        return;
    }
    let n = b.len();
    match rng.below(8) {
        0 => {
            let i = rng.below(n);
            b[i] ^= 1 << rng.below(8);
        }
        1 => {
            let i = rng.below(n);
            b[i] = BYTES[rng.below(BYTES.len())];
        }
        2 => {
            let i = rng.below(n);
            let l = (1 + rng.below(64)).min(n - i);
            b.drain(i..i + l);
        }
        3 => {
            let i = rng.below(n);
            let l = (1 + rng.below(64)).min(n - i);
            let chunk: Vec<u8> = b[i..i + l].to_vec();
            let at = rng.below(n);
            b.splice(at..at, chunk);
        }
        4 => b.truncate(rng.below(n)),
        5 if !other.is_empty() => {
            let i = rng.below(other.len());
            let l = (1 + rng.below(256)).min(other.len() - i);
            let at = rng.below(n);
            b.splice(at..at, other[i..i + l].iter().copied());
        }
        _ => {
            // A number token (digits) replaced, where there is one.
            let start = rng.below(n);
            if let Some(i) = (start..n).find(|&i| b[i].is_ascii_digit()) {
                let j = (i..n)
                    .find(|&j| !b[j].is_ascii_digit() && b[j] != b'.')
                    .unwrap_or(n);
                let t = NUMBERS[rng.below(NUMBERS.len())].as_bytes().to_vec();
                b.splice(i..j, t);
            }
        }
    }
}

/// Seeded mutation fuzzing of every reader and of the job parser, for a
/// time budget (`DEBURR_FUZZ_SECS`, default 20 s: CI's share; run it for
/// an hour by hand with `DEBURR_FUZZ_SECS=3600 cargo test --release --test
/// io_broken fuzz -- --nocapture`). A panic writes the input to
/// `target/fuzz-crashes/` and fails; a fixed crash's input goes to
/// `tests/fuzz_regressions/`, replayed first on every run.
#[test]
fn fuzz_readers_and_the_job_parser() {
    let secs: f64 = std::env::var("DEBURR_FUZZ_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20.0);
    let seed: u64 = std::env::var("DEBURR_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(25);
    let regressions = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_regressions");
    // Replay: files named `TARGET-anything` (ply, stl, obj, pcd, xyz, e57,
    // stream, load, job: the cargo-fuzz targets' names).
    if let Ok(rd) = std::fs::read_dir(&regressions) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.ends_with(".md") {
                continue;
            }
            let b = std::fs::read(e.path()).unwrap();
            let f = match name.split('-').next().unwrap_or("") {
                "ply" => Some(Format::Ply),
                "stl" => Some(Format::Stl),
                "obj" => Some(Format::Obj),
                "pcd" => Some(Format::Pcd),
                "xyz" => Some(Format::Xyz),
                "e57" => Some(Format::E57),
                _ => None,
            };
            match (f, name.split('-').next().unwrap_or("")) {
                (Some(f), _) => {
                    let _ = parse(&name, &b, f).unwrap();
                }
                (None, "stream") => parse_streamed(&name, &b).unwrap(),
                (None, "load") => parse_loaded(&b).unwrap(),
                _ => assert!(parse_job(&b).is_ok(), "{name}: PANIC in the job parser"),
            }
        }
    }
    let seeds = fuzz_seeds();
    let job_text =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo/demo.deburr.toml"))
            .unwrap();
    let mut rng = Rng::new(seed);
    let t0 = std::time::Instant::now();
    let (mut runs, mut errors) = (0usize, 0usize);
    let crash_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-crashes");
    let crash = |tag: &str, b: &[u8], runs: usize| -> String {
        std::fs::create_dir_all(&crash_dir).unwrap();
        let p = crash_dir.join(format!("{tag}-{seed}-{runs}"));
        std::fs::write(&p, b).unwrap();
        p.display().to_string()
    };
    while t0.elapsed().as_secs_f64() < secs {
        // One in eight inputs is a job file.
        if rng.below(8) == 0 {
            let mut b = job_text.clone();
            for _ in 0..1 + rng.below(4) {
                mutate(&mut b, &job_text, &mut rng);
            }
            if parse_job(&b).is_err() {
                panic!("job parser panicked: input in {}", crash("job", &b, runs));
            }
        } else {
            let k = rng.below(seeds.len());
            let (name, bytes, f) = &seeds[k];
            let other = &seeds[rng.below(seeds.len())].1;
            let mut b = bytes.clone();
            for _ in 0..1 + rng.below(6) {
                mutate(&mut b, other, &mut rng);
            }
            if matches!(f, Format::Ply | Format::Pcd) && parse_streamed(name, &b).is_err() {
                panic!(
                    "{name}: streamed reader panicked: input in {}",
                    crash("stream", &b, runs)
                );
            }
            match parse(name, &b, *f) {
                Ok(Ok(_)) => {}
                Ok(Err(e)) => {
                    errors += 1;
                    assert!(!e.is_empty());
                }
                Err(_) => {
                    let tag = f.name().to_ascii_lowercase().replace("xyz/csv text", "xyz");
                    panic!(
                        "{name}: reader panicked: input in {}",
                        crash(&tag, &b, runs)
                    );
                }
            }
        }
        runs += 1;
    }
    println!(
        "fuzz: {runs} inputs in {:.0} s (seed {seed}), {errors} named errors, 0 panics",
        t0.elapsed().as_secs_f64()
    );
    assert!(runs > 100, "only {runs} inputs in {secs} s");
}

/// Writes the fuzz seeds as the cargo-fuzz targets take them (by hand,
/// `fuzz/run.sh` does it: `DEBURR_FUZZ_SEED_DIR=DIR cargo test --test
/// io_broken write_fuzz_seeds -- --ignored`): `DIR/<target>/<name>`, one
/// folder per reader, `load` (the seeds of every format behind a unit
/// byte), `stream` (the binary PLYs and PCDs) and `job` (the demo's job as written
/// and with every parameter spelled out).
#[test]
#[ignore]
fn write_fuzz_seeds() {
    let dir = std::path::PathBuf::from(
        std::env::var("DEBURR_FUZZ_SEED_DIR").expect("DEBURR_FUZZ_SEED_DIR=folder"),
    );
    let put = |target: &str, name: &str, b: &[u8]| {
        let d = dir.join(target);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(name.replace('/', "_")), b).unwrap();
    };
    for (i, (name, b, f)) in fuzz_seeds().into_iter().enumerate() {
        let target = match f {
            Format::Ply => "ply",
            Format::Stl => "stl",
            Format::Obj => "obj",
            Format::Pcd => "pcd",
            Format::Xyz => "xyz",
            Format::E57 => "e57",
        };
        put(target, &name, &b);
        let mut l = vec![i as u8];
        l.extend_from_slice(&b);
        put("load", &name, &l);
        let binary = match f {
            Format::Ply => !b.starts_with(b"ply\nformat ascii"),
            Format::Pcd => b.windows(12).any(|w| w == b"DATA binary\n"),
            _ => false,
        };
        if binary {
            put("stream", &name, &b);
        }
    }
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo/demo.deburr.toml");
    let text = std::fs::read(&demo).unwrap();
    put("job", "demo.deburr.toml", &text);
    let job: deburr::planner::model::job::Job =
        toml::from_str(std::str::from_utf8(&text).unwrap()).unwrap();
    put("job", "full.deburr.toml", job.to_toml().unwrap().as_bytes());
}

/// The job parser and its checks on raw bytes: Ok whatever the verdict,
/// Err only on a panic.
fn parse_job(b: &[u8]) -> Result<(), ()> {
    catch_unwind(AssertUnwindSafe(|| {
        let Ok(text) = std::str::from_utf8(b) else {
            return;
        };
        if let Ok(job) = toml::from_str::<deburr::planner::model::job::Job>(text) {
            let _ = job.validate();
            let _ = job.burr_plane();
            let _ = job.robot.validate();
        }
    }))
    .map_err(|_| ())
}

/// Writes a large binary PLY (or PCD, for a path ending in .pcd) scan for
/// the streaming measurements (by
/// hand: `DEBURR_BIG_PLY=/tmp/big.ply DEBURR_BIG_POINTS=100000000 cargo
/// test --test io_broken write_a_large_scan -- --ignored`): the demo's
/// scan repeated with every copy's points jittered by up to ±0.05 mm, its
/// views and viewpoints kept.
#[test]
#[ignore]
fn write_a_large_scan() {
    use std::io::Write;
    let out = std::env::var("DEBURR_BIG_PLY").expect("DEBURR_BIG_PLY=path");
    let n: u64 = std::env::var("DEBURR_BIG_POINTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_000_000);
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo/scan.ply");
    let scan = io::load_cloud(&demo, Units::Mm).unwrap().data;
    let views = scan.views.clone().unwrap();
    let mut w = std::io::BufWriter::with_capacity(1 << 24, std::fs::File::create(&out).unwrap());
    // A path ending in .pcd gets a binary PCD (x y z and an int view field).
    let head = if out.ends_with(".pcd") {
        format!("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z view\nSIZE 4 4 4 4\nTYPE F F F I\nCOUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n")
    } else {
        let mut head =
            String::from("ply\nformat binary_little_endian 1.0\ncomment deburr point cloud, mm\n");
        for (v, p) in &scan.viewpoints {
            head += &format!("comment viewpoint {v} {} {} {}\n", p.x, p.y, p.z);
        }
        head + &format!("element vertex {n}\nproperty float x\nproperty float y\nproperty float z\nproperty int view\nend_header\n")
    };
    w.write_all(head.as_bytes()).unwrap();
    let mut rng = Rng::new(7);
    let m = scan.len() as u64;
    for i in 0..n {
        let k = (i % m) as usize;
        let p = scan.points[k];
        let j = if i < m { 0.0 } else { 0.05 };
        for c in [p.x, p.y, p.z] {
            let v = (c + rng.range(-j, j)) as f32;
            w.write_all(&v.to_le_bytes()).unwrap();
        }
        w.write_all(&(views[k] as i32).to_le_bytes()).unwrap();
    }
    w.flush().unwrap();
    println!("wrote {n} points to {out}");
}

/// A scan streamed in chunks into the 0.2 mm grid is the centroids of its
/// points per cell, exactly as grouping the whole file gives them; a
/// truncated one is named; a small one is read whole.
#[test]
fn a_streamed_scan_is_the_centroids_of_its_cells() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = small_mesh().sample_uniform(30_000, 5).unwrap();
    c.views = Some((0..c.len() as u32).map(|i| i % 3).collect());
    let p = dir.path().join("scan.ply");
    io::write_cloud_ply(&p, &c).unwrap();
    check_streamed(&p, 30_000, 0);
    // A binary PCD with normals, an rgb field, a two-element field and
    // 500 of PCL's all-NaN "no return" points among them.
    let mut b = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgb normal_x normal_y normal_z extra\nSIZE 4 4 4 4 4 4 4 2\nTYPE F F F U F F F I\nCOUNT 1 1 1 1 1 1 1 2\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 1 2 3 1 0 0 0\nPOINTS {n}\nDATA binary\n",
        n = c.len() + 500
    )
    .into_bytes();
    let normals = c.normals.clone().unwrap();
    for (k, q) in c.points.iter().enumerate() {
        if k % 60 == 0 {
            for _ in 0..3 {
                b.extend_from_slice(&f32::NAN.to_le_bytes());
            }
            b.extend_from_slice(&[0; 4 + 12 + 4]);
        }
        for v in [q.x, q.y, q.z] {
            b.extend_from_slice(&(v as f32).to_le_bytes());
        }
        b.extend_from_slice(&0x00ff8040u32.to_le_bytes());
        for v in normals[k].iter() {
            b.extend_from_slice(&(*v as f32).to_le_bytes());
        }
        b.extend_from_slice(&[7, 0, 9, 0]);
    }
    let p = dir.path().join("scan.pcd");
    std::fs::write(&p, &b).unwrap();
    check_streamed(&p, 30_000, 500);
}

/// A file of `n` points and `nan` no-return points, streamed, against the
/// same grouping by hand over the whole file; `info` streamed against the
/// whole file's; a truncated copy named.
fn check_streamed(p: &Path, n: usize, nan: usize) {
    use deburr::planner::core::progress::Progress;
    use std::collections::BTreeMap;
    let whole = io::load_cloud(p, Units::Mm).unwrap().data;
    assert_eq!(whole.len(), n);
    let none = io::load_cloud_streamed(p, Units::Mm, 1_000_000, &Progress::none()).unwrap();
    assert!(none.is_none(), "a small scan is read whole");
    let s = io::load_cloud_streamed(p, Units::Mm, 1000, &Progress::none())
        .unwrap()
        .expect("streamed");
    assert!(
        s.notes[0].contains(&format!("streamed: {} points", n + nan)),
        "{:?}",
        s.notes
    );
    if nan > 0 {
        assert!(s
            .notes
            .iter()
            .any(|m| m.contains(&format!("dropped {nan}"))));
    }
    let v = io::STREAM_VOXEL_MM;
    let views = whole.views.clone().unwrap_or_else(|| vec![0; n]);
    let mut cells: BTreeMap<[i64; 3], ([f64; 3], usize, u32)> = BTreeMap::new();
    for (k, q) in whole.points.iter().enumerate() {
        let key = [q.x, q.y, q.z].map(|c| (c / v).floor() as i64);
        let e = cells.entry(key).or_insert(([0.0; 3], 0, views[k]));
        for a in 0..3 {
            e.0[a] += q[a];
        }
        e.1 += 1;
    }
    assert_eq!(s.data.len(), cells.len());
    for ((_, (sum, n, view)), (p, sv)) in cells
        .iter()
        .zip(s.data.points.iter().zip(s.data.views.as_ref().unwrap()))
    {
        for a in 0..3 {
            assert!((sum[a] / *n as f64 - p[a]).abs() < 1e-9);
        }
        assert_eq!(view, sv);
    }
    assert!(s.data.normals.is_some() == whole.normals.is_some());
    assert_eq!(s.data.viewpoints, whole.viewpoints);
    // info: read in chunks, the same counts and box as read whole.
    let wi = io::info(p, Units::Mm).unwrap();
    let si = io::info_streamed(p, Units::Mm, 1000)
        .unwrap()
        .expect("streamed");
    assert_eq!((si.points, si.has_normals), (wi.points, wi.has_normals));
    assert_eq!((si.min_mm, si.max_mm), (wi.min_mm, wi.max_mm));
    // Truncated: named with the bytes the header promises.
    let bytes = std::fs::read(p).unwrap();
    let t = p.with_file_name(format!("cut.{}", p.extension().unwrap().to_string_lossy()));
    std::fs::write(&t, &bytes[..bytes.len() - 100]).unwrap();
    let e = io::load_cloud_streamed(&t, Units::Mm, 1000, &Progress::none())
        .unwrap_err()
        .to_string();
    assert!(e.contains("cut.") && e.contains("truncated"), "{e}");
}

/// UTF-16 text (what some Windows tools save) is named as such, whatever
/// the file is called (issue 36: it got "no ply magic" or "truncated
/// binary STL").
#[test]
fn utf16_text_is_named_as_utf16() {
    let d = tempfile::tempdir().unwrap();
    let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n";
    let le: Vec<u8> = text.encode_utf16().flat_map(|u| u.to_le_bytes()).collect();
    let be: Vec<u8> = text.encode_utf16().flat_map(|u| u.to_be_bytes()).collect();
    let with_bom: Vec<u8> = [0xFF, 0xFE].into_iter().chain(le.iter().copied()).collect();
    for (name, bytes) in [("a.ply", &le), ("b.stl", &be), ("c.xyz", &with_bom)] {
        let p = d.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let e = io::load_cloud(&p, Units::Mm).err().unwrap().to_string();
        assert!(e.contains("UTF-16") && e.contains(name), "{name}: {e}");
    }
}
