//! The serial wire protocol between a host and a controller on a device
//! (processor in the loop): one request per control step, one response.
//!
//! A frame is `COBS(body) 0x00`, where `body` is the protocol version byte
//! ([`VERSION`]), the postcard encoding of a [`Request`] or [`Response`],
//! and the CRC-32 ([`crate::crc32`]) of everything before it, little-endian.
//! COBS removes every zero byte from the body, so `0x00` only ever ends a
//! frame: a receiver that lost its place drops bytes up to the next zero and
//! is in step again. `WIRE.md` beside this file specifies the bytes.
//!
//! No allocation: frames are encoded into and decoded in place from caller
//! buffers of at most [`MAX_FRAME`] bytes; a decoded request's task text
//! borrows from the frame. Decoding never panics, whatever the bytes.
//!
//! Three layers, each importing only the ones before it: `frame` (COBS, CRC-32, version
//! byte, the byte reader), `message` ([`Request`], [`Response`] and their encodings) and
//! `server` (the device side: [`Server`] runs the blob's controller).

mod frame;
mod message;
mod server;

pub use frame::{FrameReader, WireError};
pub use message::{
    decode_request, decode_response, encode_request, encode_response, Request, Response, Status,
    Target,
};
pub use server::{bad_request, runtime_failure, Server, StepFailure};

/// The protocol version this module speaks; a frame of another version is
/// rejected with [`WireError::UnsupportedVersion`].
pub const VERSION: u8 = 3;
/// Longest frame on the wire, delimiter included.
pub const MAX_FRAME: usize = 256;
/// Most observation values a request carries.
pub const MAX_OBSERVATION: usize = 16;
/// Longest task expression text, in bytes.
pub const MAX_TASK: usize = 96;
/// The frame delimiter.
pub const DELIMITER: u8 = 0;

#[cfg(test)]
mod tests {
    use super::frame::{cobs_decode, cobs_encode};
    use super::*;
    use crate::control::DvfReward;
    use crate::crc32;
    use heapless::Vec;
    use proptest::prelude::*;

    fn request(target: Target<'_>) -> Request<'_> {
        Request {
            sequence: 7,
            seed: 0x0102_0304_0506_0708,
            observation: Vec::from_slice(&[0.5, -1.0, 0.0, 2.0, 0.25, -0.125]).unwrap(),
            target,
            reset: true,
            reward: DvfReward::Learned,
        }
    }

    fn frame_of(request: &Request<'_>) -> std::vec::Vec<u8> {
        let mut out = [0u8; MAX_FRAME];
        let len = encode_request(request, &mut out).unwrap();
        out[..len].to_vec()
    }

    fn hex(bytes: &[u8]) -> String {
        bytes.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// WIRE.md's example request, byte for byte.
    #[test]
    fn golden_request_bytes() {
        let frame = frame_of(&request(Target::Task("A|!B")));
        assert_eq!(
            hex(&frame),
            "0d0307888e98a8c0e0808101060101023f010380bf01010101010102400103803e01010ebe0104417c214201027ed46c9d00"
        );
        let mut body = frame[..frame.len() - 1].to_vec();
        assert_eq!(
            decode_request(&mut body).unwrap(),
            request(Target::Task("A|!B"))
        );
    }

    /// WIRE.md's example response, byte for byte.
    #[test]
    fn golden_response_bytes() {
        let response = Response {
            sequence: 7,
            status: Status::Ok,
            detail: 0,
            action_index: 22,
            action: Vec::from_slice(&[1.0, 0.0, -1.0]).unwrap(),
            instructions: 123_456,
        };
        let mut out = [0u8; MAX_FRAME];
        let len = encode_response(&response, &mut out).unwrap();
        assert_eq!(
            hex(&out[..len]),
            "030307010316030103803f01010101010a80bfc0c407e9088ed000"
        );
        let mut body = out[..len - 1].to_vec();
        assert_eq!(decode_response(&mut body).unwrap(), response);
    }

    #[test]
    fn every_single_bit_flip_is_rejected() {
        let frame = frame_of(&request(Target::goal(&[0.1, 0.2, 0.3]).unwrap()));
        let body = &frame[..frame.len() - 1];
        for i in 0..body.len() {
            for bit in 0..8 {
                let mut damaged = body.to_vec();
                damaged[i] ^= 1 << bit;
                assert!(decode_request(&mut damaged).is_err(), "byte {i} bit {bit}");
            }
        }
    }

    #[test]
    fn truncated_frames_and_other_versions_are_rejected() {
        let frame = frame_of(&request(Target::goal(&[0.1, 0.2, 0.3]).unwrap()));
        let body = &frame[..frame.len() - 1];
        for len in 0..body.len() {
            assert!(decode_request(&mut body[..len].to_vec()).is_err(), "{len}");
        }
        let mut bytes = [0u8; MAX_FRAME];
        bytes[0] = VERSION + 1;
        let message =
            postcard::to_slice(&request(Target::goal(&[0.0; 3]).unwrap()), &mut bytes[1..])
                .unwrap()
                .len();
        let crc = crc32(&bytes[..1 + message]);
        bytes[1 + message..5 + message].copy_from_slice(&crc.to_le_bytes());
        let mut out = [0u8; MAX_FRAME];
        let len = cobs_encode(&bytes[..5 + message], &mut out).unwrap();
        assert_eq!(
            decode_request(&mut out[..len - 1]),
            Err(WireError::UnsupportedVersion(VERSION + 1))
        );
    }

    #[test]
    fn reader_resynchronises_after_garbage_and_overlong_frames() {
        let frame = frame_of(&request(Target::Task("A&B")));
        let mut stream = vec![0x55, 0x13, 0x00];
        stream.extend(std::iter::repeat_n(0x77, MAX_FRAME + 10));
        stream.push(0);
        stream.extend(&frame[3..]);
        stream.extend(&frame);
        let mut reader = FrameReader::new();
        let mut results = std::vec::Vec::new();
        for byte in stream {
            if let Some(frame) = reader.push(byte) {
                results.push(frame.map(|f| decode_request(f).map(|r| r.sequence)));
            }
        }
        assert_eq!(results.len(), 4, "{results:?}");
        assert!(matches!(results[0], Ok(Err(_))));
        assert_eq!(results[1], Err(WireError::TooLong));
        assert!(matches!(results[2], Ok(Err(_))));
        assert_eq!(results[3], Ok(Ok(7)));
    }

    #[test]
    fn long_runs_without_zeros_use_full_blocks() {
        for len in [253, 254, 255, 300] {
            let body: std::vec::Vec<u8> = (0..len).map(|i| (i % 255 + 1) as u8).collect();
            let mut out = [0u8; 2 * MAX_FRAME];
            let n = cobs_encode(&body, &mut out).unwrap();
            assert!(!out[..n - 1].contains(&0));
            let mut frame = out[..n - 1].to_vec();
            let decoded = cobs_decode(&mut frame).unwrap();
            assert_eq!(&frame[..decoded], &body[..]);
        }
    }

    #[test]
    fn overlong_tasks_are_refused() {
        let text = "A|".repeat(60);
        let mut out = [0u8; MAX_FRAME];
        let long = request(Target::Task(&text));
        assert_eq!(encode_request(&long, &mut out), Err(WireError::TooLong));
    }

    proptest! {
        #[test]
        fn decoding_arbitrary_bytes_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = decode_request(&mut bytes.clone());
            let _ = decode_response(&mut bytes.clone());
            let mut reader = FrameReader::new();
            for byte in bytes {
                if let Some(Ok(frame)) = reader.push(byte) {
                    let _ = decode_request(frame);
                }
            }
        }

        #[test]
        fn requests_round_trip(
            sequence in any::<u32>(),
            seed in any::<u64>(),
            observation in proptest::collection::vec(-1e3f32..1e3, 0..=MAX_OBSERVATION),
            task in "[A-H|&!() ]{0,40}",
            goal in proptest::collection::vec(-2.0f32..2.0, 1..=8),
            use_goal in any::<bool>(),
            reward in prop_oneof![
                Just(DvfReward::Dense),
                Just(DvfReward::Sparse),
                Just(DvfReward::Learned)
            ],
        ) {
            let target = if use_goal { Target::goal(&goal).unwrap() } else { Target::Task(&task) };
            let request = Request {
                sequence,
                seed,
                observation: Vec::from_slice(&observation).unwrap(),
                target,
                reset: use_goal,
                reward,
            };
            let frame = frame_of(&request);
            prop_assert!(!frame[..frame.len() - 1].contains(&0));
            let mut body = frame[..frame.len() - 1].to_vec();
            prop_assert_eq!(decode_request(&mut body).unwrap(), request);
        }

        #[test]
        fn a_damaged_byte_is_rejected_or_decodes_to_the_same(
            index in any::<prop::sample::Index>(),
            value in any::<u8>(),
        ) {
            let request = request(Target::Task("(A|B)&!C"));
            let frame = frame_of(&request);
            let mut body = frame[..frame.len() - 1].to_vec();
            let i = index.index(body.len());
            let changed = body[i] != value;
            body[i] = value;
            let decoded = decode_request(&mut body);
            prop_assert!(!changed || decoded.is_err(), "{decoded:?}");
        }
    }
}
