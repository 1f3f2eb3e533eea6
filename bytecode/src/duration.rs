//! Durations as text, one way in and one way out: the source's literals,
//! scenario and CLI durations, and `string(d)` all use this table, so that
//! what RPL prints is what it reads (`1h10min`, `250ms`, `1s500ms`).

use core::fmt;

/// The units, largest first, with their microseconds. A duration is written
/// as number-unit pairs in this order, each unit at most once.
pub const UNITS: [(&str, i64); 5] = [
    ("h", 3_600_000_000),
    ("min", 60_000_000),
    ("s", 1_000_000),
    ("ms", 1_000),
    ("us", 1),
];

/// Parses `1h30min`, `1.5s`, `250ms`, `1s500ms`: number-unit pairs with
/// units in decreasing order, each at most once; a number may have a
/// fraction (`1.5s`) and `_` between digits. The value must be a whole
/// number of microseconds and fit in i64. No sign, no spaces.
pub fn parse(text: &str) -> Option<i64> {
    let mut rest = text;
    let mut total: i64 = 0;
    let mut next_unit = 0usize;
    if rest.is_empty() {
        return None;
    }
    while !rest.is_empty() {
        let num_len = rest
            .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '_'))
            .unwrap_or(rest.len());
        let (number, after) = rest.split_at(num_len);
        let unit_len = after
            .find(|c: char| !c.is_ascii_alphabetic())
            .unwrap_or(after.len());
        let (unit, tail) = after.split_at(unit_len);
        let i = UNITS[next_unit..].iter().position(|(u, _)| *u == unit)? + next_unit;
        next_unit = i + 1;
        total = total.checked_add(scaled(number, UNITS[i].1)?)?;
        rest = tail;
    }
    Some(total)
}

/// `number × scale` for a decimal `number` (digits, `_` between them, an
/// optional fraction), if it is a whole number of microseconds.
fn scaled(number: &str, scale: i64) -> Option<i64> {
    if !number.starts_with(|c: char| c.is_ascii_digit()) || number.ends_with(['_', '.']) {
        return None;
    }
    let (whole, frac) = number.split_once('.').unwrap_or((number, ""));
    if frac.starts_with('_') || frac.contains('.') {
        return None;
    }
    let mut total: i64 = 0;
    for d in whole.bytes().filter(|&b| b != b'_') {
        total = total.checked_mul(10)?.checked_add(i64::from(d - b'0'))?;
    }
    let mut total = total.checked_mul(scale)?;
    let mut unit = scale;
    for d in frac.bytes().filter(|&b| b != b'_') {
        let digit = i64::from(d - b'0');
        if digit != 0 && unit % 10 != 0 {
            return None;
        }
        unit /= 10;
        total = total.checked_add(digit.checked_mul(unit)?)?;
    }
    Some(total)
}

/// Writes `us` in the canonical form [`parse`] reads back: the nonzero
/// units largest first (`1h10min`, `1s500ms`, `7us`), `0s` for zero, a `-`
/// before a negative one.
pub fn write(us: i64, f: &mut impl fmt::Write) -> fmt::Result {
    if us == 0 {
        return f.write_str("0s");
    }
    if us < 0 {
        f.write_char('-')?;
    }
    let mut rest = us.unsigned_abs();
    for (unit, scale) in UNITS {
        let n = rest / scale as u64;
        if n > 0 {
            write!(f, "{n}{unit}")?;
            rest %= scale as u64;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    #[allow(unused_imports)]
    use crate::prelude::*;

    fn text(us: i64) -> String {
        let mut s = String::new();
        write(us, &mut s).unwrap();
        s
    }

    #[test]
    fn the_canonical_form() {
        assert_eq!(text(4_200_000_000), "1h10min");
        assert_eq!(text(250_000), "250ms");
        assert_eq!(text(1_500_000), "1s500ms");
        assert_eq!(text(90_000_000), "1min30s");
        assert_eq!(text(7), "7us");
        assert_eq!(text(0), "0s");
        assert_eq!(text(-1_000_001), "-1s1us");
        assert_eq!(text(81_600_000_000), "22h40min");
        assert_eq!(text(i64::MIN), "-2562047788h54s775ms808us");
    }

    #[test]
    fn parse_reads_what_write_writes_and_more() {
        for us in [
            1,
            7,
            999,
            1_000,
            1_500_000,
            90_000_000,
            4_200_000_000,
            i64::MAX,
        ] {
            assert_eq!(parse(&text(us)), Some(us), "{}", text(us));
        }
        assert_eq!(parse("1.5s"), Some(1_500_000));
        assert_eq!(parse("0.1s"), Some(100_000));
        assert_eq!(parse("1h30min"), Some(5_400_000_000));
        assert_eq!(parse("1_000ms"), Some(1_000_000));
        assert_eq!(parse("2h0.5min"), Some(7_230_000_000));
        for bad in [
            "",
            "5",
            "5m",
            "1.2.3s",
            "s",
            "1h 2min",
            "-1s",
            "30min1h",
            "1s1s",
            "0.5us",
            "1.s",
            "_1s",
            "1_s",
            "9999999999999999h",
            "1sx",
        ] {
            assert_eq!(parse(bad), None, "{bad}");
        }
    }
}
