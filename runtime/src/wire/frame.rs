//! Frames: `COBS(version, body, CRC-32) 0x00`, and the reader that finds them in a byte
//! stream. Knows nothing of what the body holds.
use serde::{Deserialize, Serialize};

use super::{DELIMITER, MAX_FRAME, VERSION};
use crate::crc32;

/// Why a frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WireError {
    /// The output buffer cannot hold the frame, or a frame is longer than
    /// [`MAX_FRAME`].
    TooLong,
    /// The COBS encoding is broken (a zero inside, a block past the end).
    Cobs,
    /// Too short to hold a version byte and a CRC.
    TooShort,
    /// The CRC-32 does not match the body: the frame was damaged.
    Checksum,
    /// Another protocol version.
    UnsupportedVersion(u8),
    /// The body does not decode as the message, or has bytes left over.
    Malformed,
}

impl WireError {
    /// A stable number for the error, carried in [`Response::detail`](super::Response::detail).
    pub fn code(self) -> u16 {
        match self {
            WireError::TooLong => 1,
            WireError::Cobs => 2,
            WireError::TooShort => 3,
            WireError::Checksum => 4,
            WireError::UnsupportedVersion(_) => 5,
            WireError::Malformed => 6,
        }
    }
}

impl core::fmt::Display for WireError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            WireError::TooLong => write!(f, "frame longer than {MAX_FRAME} bytes"),
            WireError::Cobs => f.write_str("broken COBS encoding"),
            WireError::TooShort => f.write_str("frame too short for version and CRC"),
            WireError::Checksum => f.write_str("CRC-32 mismatch: frame damaged"),
            WireError::UnsupportedVersion(v) => {
                write!(f, "wire protocol version {v}, this side speaks {VERSION}")
            }
            WireError::Malformed => f.write_str("frame body does not decode"),
        }
    }
}

/// COBS-encodes `body` into `out` and appends the delimiter; returns the
/// frame length. Each block is a code byte `n` (1..=255) then `n - 1`
/// non-zero bytes; a code below 255 stands for a zero after its block.
pub(super) fn cobs_encode(body: &[u8], out: &mut [u8]) -> Result<usize, WireError> {
    // The worst case: one code byte per 254 body bytes, plus one, plus the delimiter.
    if body.len() + body.len() / 254 + 2 > out.len() {
        return Err(WireError::TooLong);
    }
    let mut code_at = 0;
    let mut write = 1;
    let mut code = 1u8;
    for &byte in body {
        if byte == 0 {
            *out.get_mut(code_at).ok_or(WireError::TooLong)? = code;
            code_at = write;
            write += 1;
            code = 1;
        } else {
            *out.get_mut(write).ok_or(WireError::TooLong)? = byte;
            write += 1;
            code += 1;
            if code == 0xFF {
                *out.get_mut(code_at).ok_or(WireError::TooLong)? = code;
                code_at = write;
                write += 1;
                code = 1;
            }
        }
    }
    *out.get_mut(code_at).ok_or(WireError::TooLong)? = code;
    *out.get_mut(write).ok_or(WireError::TooLong)? = DELIMITER;
    Ok(write + 1)
}

/// Decodes a COBS frame (without its delimiter) in place; returns the
/// body's length (the body is `frame[..length]`).
pub(super) fn cobs_decode(frame: &mut [u8]) -> Result<usize, WireError> {
    let mut read = 0;
    let mut write = 0;
    while read < frame.len() {
        let code = *frame.get(read).ok_or(WireError::Cobs)?;
        if code == 0 {
            return Err(WireError::Cobs);
        }
        read += 1;
        let end = read + usize::from(code) - 1;
        if end > frame.len() {
            return Err(WireError::Cobs);
        }
        while read < end {
            let byte = *frame.get(read).ok_or(WireError::Cobs)?;
            if byte == 0 {
                return Err(WireError::Cobs);
            }
            *frame.get_mut(write).ok_or(WireError::Cobs)? = byte;
            read += 1;
            write += 1;
        }
        // A short block stands for a zero, except at the very end.
        if code < 0xFF && read < frame.len() {
            *frame.get_mut(write).ok_or(WireError::Cobs)? = 0;
            write += 1;
        }
    }
    Ok(write)
}

/// Encodes `message` as a frame into `out`; returns the frame's length,
/// delimiter included.
pub(super) fn encode<T: Serialize>(message: &T, out: &mut [u8]) -> Result<usize, WireError> {
    let mut body = [0u8; MAX_FRAME];
    let (version, rest) = body.split_first_mut().ok_or(WireError::TooLong)?;
    *version = VERSION;
    let used = postcard::to_slice(message, rest)
        .map_err(|_| WireError::TooLong)?
        .len();
    let crc_at = 1 + used;
    let crc = crc32(body.get(..crc_at).ok_or(WireError::TooLong)?);
    body.get_mut(crc_at..crc_at + 4)
        .ok_or(WireError::TooLong)?
        .copy_from_slice(&crc.to_le_bytes());
    let frame = cobs_encode(body.get(..crc_at + 4).ok_or(WireError::TooLong)?, out)?;
    if frame > MAX_FRAME {
        return Err(WireError::TooLong);
    }
    Ok(frame)
}

/// Checks and unwraps a frame (without its delimiter) in place; returns
/// the postcard bytes of the message.
pub(super) fn unwrap_frame(frame: &mut [u8]) -> Result<&[u8], WireError> {
    if frame.len() >= MAX_FRAME {
        return Err(WireError::TooLong);
    }
    let len = cobs_decode(frame)?;
    let body = frame.get(..len).ok_or(WireError::Cobs)?;
    let crc_at = len.checked_sub(4).filter(|&at| at >= 1);
    let crc_at = crc_at.ok_or(WireError::TooShort)?;
    let (checked, crc) = body.split_at_checked(crc_at).ok_or(WireError::TooShort)?;
    let stored = u32::from_le_bytes(crc.try_into().map_err(|_| WireError::TooShort)?);
    if crc32(checked) != stored {
        return Err(WireError::Checksum);
    }
    match checked.split_first() {
        Some((&VERSION, message)) => Ok(message),
        Some((&other, _)) => Err(WireError::UnsupportedVersion(other)),
        None => Err(WireError::TooShort),
    }
}

/// Decodes postcard bytes that must be consumed exactly.
pub(super) fn decode_exact<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, WireError> {
    match postcard::take_from_bytes(bytes) {
        Ok((message, [])) => Ok(message),
        _ => Err(WireError::Malformed),
    }
}

/// Collects bytes into frames: push every received byte; at each delimiter
/// it hands out the frame before it. A frame longer than [`MAX_FRAME`] is
/// dropped whole (reported once, at its delimiter), which resynchronises
/// the receiver on the next frame.
#[derive(Debug, Clone)]
pub struct FrameReader {
    buffer: [u8; MAX_FRAME],
    len: usize,
    overflowed: bool,
}

impl Default for FrameReader {
    fn default() -> Self {
        FrameReader {
            buffer: [0; MAX_FRAME],
            len: 0,
            overflowed: false,
        }
    }
}

impl FrameReader {
    /// An empty reader.
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes one byte. At a delimiter returns the frame before it (without
    /// the delimiter; empty frames, such as a lone delimiter sent to flush a
    /// partial frame, are skipped), or [`WireError::TooLong`] for an
    /// overlong one.
    pub fn push(&mut self, byte: u8) -> Option<Result<&mut [u8], WireError>> {
        if byte != DELIMITER {
            match self.buffer.get_mut(self.len) {
                Some(slot) if !self.overflowed => {
                    *slot = byte;
                    self.len += 1;
                }
                _ => self.overflowed = true,
            }
            return None;
        }
        let (len, overflowed) = (self.len, self.overflowed);
        self.len = 0;
        self.overflowed = false;
        if overflowed {
            return Some(Err(WireError::TooLong));
        }
        if len == 0 {
            return None;
        }
        self.buffer.get_mut(..len).map(Ok)
    }
}
