//! TFRecord framing, the container of event files: each record is its length (u64, little
//! endian), the masked CRC-32C of those 8 bytes, the data, and the data's masked CRC-32C.

use std::io::{self, Write};

/// TFRecord's CRC mask: a CRC stored beside data it covers is rotated and offset, so that
/// the CRC of a string holding CRCs stays well mixed.
fn masked_crc(bytes: &[u8]) -> u32 {
    let crc = crc32c::crc32c(bytes);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// Writes `data` as one record.
pub fn write_record(out: &mut impl Write, data: &[u8]) -> io::Result<()> {
    let len = (data.len() as u64).to_le_bytes();
    out.write_all(&len)?;
    out.write_all(&masked_crc(&len).to_le_bytes())?;
    out.write_all(data)?;
    out.write_all(&masked_crc(data).to_le_bytes())
}

/// The complete, intact records at the start of `bytes`, and the number of bytes they take. A
/// record cut short (a writer killed mid-record) or damaged ends the list.
pub fn read_records(bytes: &[u8]) -> (Vec<&[u8]>, usize) {
    let mut records = Vec::new();
    let mut at = 0;
    while let Some(header) = bytes.get(at..at + 12) {
        let (len, len_crc) = header.split_at(8);
        if masked_crc(len) != u32::from_le_bytes(len_crc.try_into().expect("4 bytes")) {
            break;
        }
        let n = u64::from_le_bytes(len.try_into().expect("8 bytes"));
        let Some(end) = usize::try_from(n)
            .ok()
            .and_then(|n| (at + 12).checked_add(n))
        else {
            break;
        };
        let (Some(data), Some(crc)) = (bytes.get(at + 12..end), bytes.get(end..end + 4)) else {
            break;
        };
        if masked_crc(data) != u32::from_le_bytes(crc.try_into().expect("4 bytes")) {
            break;
        }
        records.push(data);
        at = end + 4;
    }
    (records, at)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_framing_matches_tensorflow_s_for_an_empty_and_a_short_record() {
        // The bytes TensorBoard's own `RecordWriter` writes for b"" and b"abc".
        let mut out = Vec::new();
        write_record(&mut out, b"").unwrap();
        assert_eq!(
            out,
            [0, 0, 0, 0, 0, 0, 0, 0, 41, 3, 152, 7, 216, 234, 130, 162]
        );
        out.clear();
        write_record(&mut out, b"abc").unwrap();
        let abc = [
            3, 0, 0, 0, 0, 0, 0, 0, 176, 153, 73, 14, 97, 98, 99, 110, 87, 241, 33,
        ];
        assert_eq!(out, abc);
    }

    #[test]
    fn a_cut_or_damaged_record_ends_what_is_read() {
        let mut out = Vec::new();
        for data in [&b"one"[..], b"two", b"three"] {
            write_record(&mut out, data).unwrap();
        }
        let (records, used) = read_records(&out);
        assert_eq!(records, [&b"one"[..], b"two", b"three"]);
        assert_eq!(used, out.len());
        let (records, used) = read_records(&out[..out.len() - 1]);
        assert_eq!(records, [&b"one"[..], b"two"]);
        assert_eq!(used, 2 * 19);
        out[19 + 12] ^= 1; // "two"'s first byte
        assert_eq!(read_records(&out).0, [&b"one"[..]]);
    }
}
