//! What the streamed reader holds, counted by the allocator: the figure its
//! refusal gives is what it holds, and it never passes its budget (issue
//! 36: a 31M-point sparse scan was refused at "about 3.0 GB" after peaking
//! at 7.1 GB; one grid of 30M cells doubling held its old and new tables at
//! once, uncounted).

use deburr::planner::core::progress::Progress;
use deburr::planner::io::{stream_cloud_within, Units};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static NOW: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is passed on to the system allocator unchanged; the
// counters only add and subtract the sizes it was given.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = System.alloc(l);
        if !p.is_null() {
            let now = NOW.fetch_add(l.size(), Ordering::SeqCst) + l.size();
            PEAK.fetch_max(now, Ordering::SeqCst);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l);
        NOW.fetch_sub(l.size(), Ordering::SeqCst);
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// A binary PLY of `n` points spread over a 10 m cube (each point its own
/// 0.2 mm cell: the sparse scan that fills the grid fastest).
fn sparse_ply(n: usize) -> Vec<u8> {
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    )
    .into_bytes();
    let mut s = 0x2545_f491_4f6c_dd1du64;
    for _ in 0..n * 3 {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let v = (s >> 40) as f32 / (1u64 << 24) as f32 * 10_000.0;
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

/// The "hold about X" figure of a refusal, bytes.
fn held_figure(msg: &str) -> f64 {
    let rest = msg.split("hold about ").nth(1).expect(msg);
    let mut it = rest.split_whitespace();
    let v: f64 = it.next().unwrap().parse().unwrap();
    match it.next().unwrap().trim_end_matches(';') {
        "GB" => v * 1e9,
        "MB" => v * 1e6,
        u => panic!("unit {u} in {msg}"),
    }
}

#[test]
fn the_streamed_reader_stays_in_its_budget_and_says_what_it_holds() {
    let file = sparse_ply(1_500_000);
    let path = std::path::Path::new("sparse.ply");
    let mut refused = 0;
    for budget in [30e6, 80e6, 160e6, 400e6] {
        let base = NOW.load(Ordering::SeqCst);
        PEAK.store(base, Ordering::SeqCst);
        let r = stream_cloud_within(
            path,
            std::io::Cursor::new(&file),
            (file.len() as u64, 0),
            Units::Mm,
            budget as u64,
            &Progress::none(),
        );
        let peak = (PEAK.load(Ordering::SeqCst) - base) as f64;
        assert!(peak <= budget, "budget {budget}: peak {peak}");
        match r {
            Err(e) => {
                refused += 1;
                let msg = e.to_string();
                assert!(
                    msg.contains("sparse.ply") && msg.contains("budget"),
                    "{msg}"
                );
                let held = held_figure(&msg);
                assert!(
                    (peak - held).abs() <= 0.2 * held,
                    "budget {budget}: peak {peak}, the message says {held}: {msg}"
                );
            }
            Ok(l) => assert_eq!(l.unwrap().data.len(), 1_500_000),
        }
    }
    // The small budgets refuse, the large one reads the scan.
    assert_eq!(refused, 3);
}
