//! libFuzzer target: the E57 reader on arbitrary bytes. It must answer
//! with points or a named error; a panic is a crash. E57 keeps a CRC-32C
//! at the end of every 1024-byte page, so nearly every mutation fails the
//! first page's check: each input is also read with its pages'
//! checksums recomputed, which lets the mutations reach the header, the
//! XML and the binary sections behind it.
#![no_main]

use deburr::planner::io::{parse_raw, Format};
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use std::sync::OnceLock;

/// E57's physical page and the checksum at its end.
const PAGE: usize = 1024;
const CRC: usize = 4;

/// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), table-driven.
fn crc32c(data: &[u8]) -> u32 {
    static TABLE: OnceLock<[u32; 256]> = OnceLock::new();
    let t = TABLE.get_or_init(|| {
        let mut t = [0u32; 256];
        for (i, e) in t.iter_mut().enumerate() {
            let mut c = i as u32;
            for _ in 0..8 {
                c = if c & 1 == 1 {
                    (c >> 1) ^ 0x82F6_3B78
                } else {
                    c >> 1
                };
            }
            *e = c;
        }
        t
    });
    !data.iter().fold(!0u32, |c, &b| {
        t[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8)
    })
}

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz.e57");
    let _ = parse_raw(path, data, Format::E57);
    let mut b = data.to_vec();
    for page in b.chunks_exact_mut(PAGE) {
        let c = crc32c(&page[..PAGE - CRC]);
        page[PAGE - CRC..].copy_from_slice(&c.to_be_bytes());
    }
    let _ = parse_raw(path, &b, Format::E57);
});
