//! UTC dates and times from the system clock (no time-zone database).

/// The civil date `YYYY-MM-DD` and time `HHMMSS` of `secs` since the Unix
/// epoch, UTC (Howard Hinnant's days-to-civil algorithm).
pub fn utc(secs: u64) -> (String, String) {
    let secs = secs as i64;
    let days = secs.div_euclid(86_400);
    let tod = secs.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    (
        format!("{:04}-{:02}-{:02}", if m <= 2 { y + 1 } else { y }, m, d),
        format!("{:02}{:02}{:02}", tod / 3600, tod / 60 % 60, tod % 60),
    )
}

/// Seconds since the Unix epoch now (0 before it).
pub fn now_secs() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

/// Today's date, UTC, `YYYY-MM-DD`.
pub fn today_utc() -> String {
    utc(now_secs()).0
}

#[cfg(test)]
mod tests {
    #[test]
    fn known_dates() {
        assert_eq!(super::utc(0), ("1970-01-01".into(), "000000".into()));
        // 2026-12-18 14:33:41 UTC.
        assert_eq!(
            super::utc(1_797_604_421),
            ("2026-12-18".into(), "143341".into())
        );
        assert_eq!(super::utc(951_782_400).0, "2000-02-29");
    }
}
