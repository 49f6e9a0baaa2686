//! Where each buffer of a network lives in the scratch arena: one after
//! another in declaration order, each starting on a 4-byte boundary.

use core::ops::Range;

use crate::format::{BufferDesc, Element, MAX_BUFFERS};

/// Byte ranges of a network's buffers in its scratch arena.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    ends: [usize; MAX_BUFFERS],
    starts: [usize; MAX_BUFFERS],
    count: usize,
}

/// Bytes one element of a buffer takes.
pub(crate) fn element_bytes(element: Element) -> usize {
    match element {
        Element::F32 => 4,
        Element::I8 { .. } => 1,
    }
}

impl Layout {
    /// Lays out `buffers` (at most [`MAX_BUFFERS`]; more are ignored, the
    /// format cannot hold more).
    pub(crate) fn of(buffers: &[BufferDesc]) -> Self {
        let mut layout = Layout {
            ends: [0; MAX_BUFFERS],
            starts: [0; MAX_BUFFERS],
            count: 0,
        };
        let mut next = 0usize;
        let slots = layout.starts.iter_mut().zip(layout.ends.iter_mut());
        for ((start, end), buffer) in slots.zip(buffers) {
            // At most 16 buffers of 65535 4-byte elements: no overflow on 32 bits.
            *start = next;
            *end = next + usize::from(buffer.len) * element_bytes(buffer.element);
            next = (*end + 3) & !3;
            layout.count += 1;
        }
        layout
    }

    /// Bytes of scratch the network needs.
    pub(crate) fn total(&self) -> usize {
        self.count
            .checked_sub(1)
            .and_then(|last| self.ends.get(last))
            .copied()
            .unwrap_or(0)
    }

    /// The byte range of buffer `id`.
    pub(crate) fn range(&self, id: u8) -> Option<Range<usize>> {
        let id = usize::from(id);
        if id >= self.count {
            return None;
        }
        Some(*self.starts.get(id)?..*self.ends.get(id)?)
    }
}
