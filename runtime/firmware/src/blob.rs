//! The model blob's flash region (`BLOB` in `memory.x`): written apart from
//! the firmware (qemu's generic loader, a flash partition on a board), so one
//! firmware build serves every blob. Reading memory by its address needs
//! `unsafe`, confined to this module.
#![allow(unsafe_code)]

use microvalue_runtime::format::HEADER_LEN;

extern "C" {
    /// First byte of the blob region (`memory.x`).
    static __blob_start: u8;
    /// First byte after the blob region (`memory.x`).
    static __blob_end: u8;
}

/// Where the header holds the payload's length (`runtime/src/FORMAT.md`).
const PAYLOAD_LEN_FIELD: core::ops::Range<usize> = 8..12;

/// The region's first address, for messages.
pub fn address() -> usize {
    core::ptr::addr_of!(__blob_start) as usize
}

/// The whole region, blob or not.
fn region() -> &'static [u8] {
    let start = core::ptr::addr_of!(__blob_start);
    let len = (core::ptr::addr_of!(__blob_end) as usize).saturating_sub(start as usize);
    // SAFETY: the linker script reserves `__blob_start..__blob_end` and links
    // nothing there, so no Rust object aliases it; it is readable memory on
    // every target of this crate (code memory of mps2-an386, a flash partition
    // on a board), holds some byte everywhere even where nothing was loaded,
    // and nothing writes it while the firmware runs, so a shared `'static`
    // borrow of it is sound. `len` is the region's size, far below
    // `isize::MAX`, and bytes need no alignment.
    unsafe { core::slice::from_raw_parts(start, len) }
}

/// The blob stored at the region's start: as many bytes as its header says
/// (`16 + payload length`), at most the region. The header is not trusted
/// here: `Model::from_bytes` checks it and the rest, and rejects an empty
/// region (erased flash, or nothing loaded) as a bad magic.
pub fn stored() -> &'static [u8] {
    let region = region();
    let len = match region.get(PAYLOAD_LEN_FIELD) {
        Some(&[b0, b1, b2, b3]) => {
            HEADER_LEN.saturating_add(u32::from_le_bytes([b0, b1, b2, b3]) as usize)
        }
        _ => region.len(),
    };
    region.get(..len).unwrap_or(region)
}
