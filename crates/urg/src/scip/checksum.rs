//! SCIP's one-character line checksum, and writing and checking the lines that carry it.
//!
//! Every line of a reply except the echo and the closing blank line ends in a check character
//! computed from the bytes before it:
//!
//! ```text
//!   ┌─ data ─┐┌sum┐
//!    0 0      P   LF        status line: sum over "00"
//!    < S f k  P   LF        TM1 time / scan timestamp / scan data block (≤ 64 chars)
//!    D M I N : 2 0 ; 4 LF   VV/PP/II "KEY:value;sum": the ';' is not summed
//!
//!   sum = ((Σ data bytes) & 0x3F) + 0x30          "Hokuyo" → 'o'
//! ```
//!
//! One old UTM-30LX firmware left `<-…` comments out of the sum of info lines
//! (`SCSP:Initial(2400[rpm])<-Default setting by user;S`), so both forms are accepted there.
//! The encoder ([`super::reply`]) writes through the same functions, so the two sides cannot
//! disagree about a line's layout.

/// Separator before the sum on VV/PP/II lines; never summed.
const INFO_SEPARATOR: u8 = b';';
/// Start of a comment that one old firmware left out of the sum.
const COMMENT_START: &[u8] = b"<-";

/// Sum character of `data`.
pub fn sum(data: &[u8]) -> u8 {
    let total = data.iter().fold(0u8, |acc, &b| acc.wrapping_add(b));
    (total & 0x3F) + 0x30
}

/// Why a sum-terminated line does not verify.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineFault {
    /// The line is too short to hold its sum (and, for info lines, the `;`).
    TooShort,
    /// An info line without the `;` before its sum.
    NoSeparator,
    /// `expected` is computed from the data, `actual` is the character received.
    Mismatch { expected: u8, actual: u8 },
}

/// Checks a `data + sum` line and returns its data.
pub fn check_line(line: &[u8]) -> Result<&[u8], LineFault> {
    let (&actual, data) = line.split_last().ok_or(LineFault::TooShort)?;
    let expected = sum(data);
    if expected == actual {
        Ok(data)
    } else {
        Err(LineFault::Mismatch { expected, actual })
    }
}

/// Checks a `KEY:value;sum` line and returns `KEY:value`.
pub fn check_info_line(line: &[u8]) -> Result<&[u8], LineFault> {
    let (&actual, rest) = line.split_last().ok_or(LineFault::TooShort)?;
    let (&separator, data) = rest.split_last().ok_or(LineFault::TooShort)?;
    if separator != INFO_SEPARATOR {
        return Err(LineFault::NoSeparator);
    }
    let expected = sum(data);
    let old_form = || {
        find(data, COMMENT_START)
            .and_then(|at| data.get(..at))
            .is_some_and(|summed| sum(summed) == actual)
    };
    if expected == actual || old_form() {
        Ok(data)
    } else {
        Err(LineFault::Mismatch { expected, actual })
    }
}

/// Appends `data`, its sum and LF.
pub fn push_line(out: &mut Vec<u8>, data: &[u8]) {
    out.extend_from_slice(data);
    out.push(sum(data));
    out.push(b'\n');
}

/// Appends `data` (a `KEY:value`), `;`, its sum and LF.
pub fn push_info_line(out: &mut Vec<u8>, data: &[u8]) {
    out.extend_from_slice(data);
    out.push(INFO_SEPARATOR);
    out.push(sum(data));
    out.push(b'\n');
}

/// Position of the first occurrence of `needle` in `haystack`.
pub(crate) fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_example() {
        assert_eq!(sum(b"Hokuyo"), b'o');
        assert_eq!(sum(b"00"), b'P');
        assert_eq!(sum(b"99"), b'b');
    }

    #[test]
    fn plain_lines() {
        assert_eq!(check_line(b"00P"), Ok(&b"00"[..]));
        assert_eq!(check_line(b"JUGnD"), Ok(&b"JUGn"[..]));
        assert_eq!(
            check_line(b"00Q"),
            Err(LineFault::Mismatch {
                expected: b'P',
                actual: b'Q'
            })
        );
        assert_eq!(check_line(b""), Err(LineFault::TooShort));
    }

    #[test]
    fn info_lines_exclude_the_separator() {
        assert_eq!(check_info_line(b"DMIN:20;4"), Ok(&b"DMIN:20"[..]));
        assert_eq!(check_info_line(b"DMIN:20:4"), Err(LineFault::NoSeparator));
        assert_eq!(check_info_line(b";"), Err(LineFault::TooShort));
    }

    #[test]
    fn info_lines_accept_the_old_comment_form() {
        let data = b"SCSP:Initial(2400[rpm])<-Default setting by user";
        let full = sum(data);
        let old = sum(b"SCSP:Initial(2400[rpm])");
        assert_ne!(full, old);
        for s in [full, old] {
            let mut line = data.to_vec();
            line.extend_from_slice(&[b';', s]);
            assert_eq!(check_info_line(&line), Ok(&data[..]));
        }
    }

    #[test]
    fn writers_match_checkers() {
        let mut out = Vec::new();
        push_line(&mut out, b"99");
        push_info_line(&mut out, b"PROT:SCIP 2.0");
        assert_eq!(out, b"99b\nPROT:SCIP 2.0;N\n");
    }
}
