//! CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), the checksum of a
//! model blob's payload. Table-driven: 1 KiB of flash, one table look-up per byte.

const POLYNOMIAL: u32 = 0xEDB8_8320;

// Evaluated at compile time: an out-of-bounds index would fail the build.
#[allow(clippy::indexing_slicing)]
const TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut byte = 0;
    while byte < 256 {
        let mut crc = byte as u32;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ POLYNOMIAL
            } else {
                crc >> 1
            };
            bit += 1;
        }
        table[byte] = crc;
        byte += 1;
    }
    table
};

/// CRC-32 of `bytes`, as zlib, PNG and `crc32fast` compute it.
///
/// ```
/// assert_eq!(microvalue_runtime::crc32(b"123456789"), 0xCBF4_3926);
/// ```
pub fn crc32(bytes: &[u8]) -> u32 {
    !bytes.iter().fold(!0u32, |crc, &byte| {
        let index = ((crc ^ u32::from(byte)) & 0xFF) as u8;
        // A u8 index into a 256-entry table cannot be out of bounds.
        #[allow(clippy::indexing_slicing)]
        let entry = TABLE[usize::from(index)];
        (crc >> 8) ^ entry
    })
}

#[cfg(test)]
mod tests {
    use super::crc32;
    use proptest::prelude::*;

    #[test]
    fn empty_input_has_crc_zero() {
        assert_eq!(crc32(&[]), 0);
    }

    proptest! {
        #[test]
        fn agrees_with_crc32fast(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            prop_assert_eq!(crc32(&bytes), crc32fast::hash(&bytes));
        }
    }
}
