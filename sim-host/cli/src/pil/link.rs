//! The host side of the serial link: a [`Transport`] moves bytes, a
//! [`Link`] exchanges one request for its response over it and survives
//! damaged, lost and repeated frames.
use std::io::{Read, Write};
use std::process::{Child, ChildStdin};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use microvalue_runtime::wire::{
    decode_response, encode_request, FrameReader, Request, Response, Status, WireError, DELIMITER,
    MAX_FRAME,
};

/// Why an exchange failed.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The device did not answer within the timeout on any try.
    #[error(
        "no valid response after {tries} tries ({timeout:?} each): the device does not answer"
    )]
    NoResponse {
        /// Tries made.
        tries: u32,
        /// Wait per try.
        timeout: Duration,
    },
    /// The device closed the link (qemu exited).
    #[error("the device closed the serial link (qemu exited)")]
    Closed,
    /// The request cannot be framed (too long).
    #[error("request cannot be framed: {0}")]
    Frame(WireError),
    /// Writing to the device failed.
    #[error("writing to the device: {0}")]
    Io(#[from] std::io::Error),
}

/// A byte stream to and from a device.
pub trait Transport {
    /// Sends `bytes`.
    fn send(&mut self, bytes: &[u8]) -> Result<(), LinkError>;
    /// The next received byte, or `None` if none arrives by `deadline`.
    fn receive(&mut self, deadline: Instant) -> Result<Option<u8>, LinkError>;
}

/// qemu's `-serial stdio`: its stdin and stdout, read on a thread so a
/// wait can time out.
pub struct QemuTransport {
    child: Child,
    stdin: ChildStdin,
    bytes: Receiver<Vec<u8>>,
    pending: std::collections::VecDeque<u8>,
}

impl QemuTransport {
    /// Takes over a started qemu whose stdin and stdout are piped.
    pub fn new(mut child: Child) -> std::io::Result<Self> {
        let missing = || std::io::Error::other("qemu's stdin and stdout must be piped");
        let stdin = child.stdin.take().ok_or_else(missing)?;
        let mut stdout = child.stdout.take().ok_or_else(missing)?;
        let (sender, bytes) = mpsc::channel();
        std::thread::spawn(move || {
            let mut buffer = [0u8; 512];
            while let Ok(n @ 1..) = stdout.read(&mut buffer) {
                if sender.send(buffer[..n].to_vec()).is_err() {
                    break;
                }
            }
        });
        Ok(QemuTransport {
            child,
            stdin,
            bytes,
            pending: Default::default(),
        })
    }
}

impl Transport for QemuTransport {
    fn send(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        self.stdin.write_all(bytes)?;
        self.stdin.flush()?;
        Ok(())
    }

    fn receive(&mut self, deadline: Instant) -> Result<Option<u8>, LinkError> {
        if let Some(byte) = self.pending.pop_front() {
            return Ok(Some(byte));
        }
        let wait = deadline.saturating_duration_since(Instant::now());
        match self.bytes.recv_timeout(wait) {
            Ok(chunk) => {
                self.pending.extend(chunk);
                Ok(self.pending.pop_front())
            }
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => Err(LinkError::Closed),
        }
    }
}

impl Drop for QemuTransport {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Timeouts and retries of a [`Link`].
#[derive(Debug, Clone, Copy)]
pub struct LinkSettings {
    /// How long to wait for the response to one try.
    pub timeout: Duration,
    /// Tries per request before giving up.
    pub tries: u32,
}

impl Default for LinkSettings {
    fn default() -> Self {
        // A DVF step of 6.7 M instructions takes well under a second in qemu.
        LinkSettings {
            timeout: Duration::from_secs(5),
            tries: 5,
        }
    }
}

/// Counts of what the link recovered from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Requests answered.
    pub exchanges: u64,
    /// Requests sent again (timeout or a `BadFrame` answer).
    pub retries: u64,
    /// Received frames that failed to decode.
    pub rejected_frames: u64,
    /// Valid responses to another sequence number (duplicates, stale).
    pub stale_responses: u64,
}

/// One request, one response, over a [`Transport`]: every try starts with
/// a lone delimiter (ending any partial frame the device holds) and the
/// request frame; the response is the first frame that decodes with the
/// request's sequence number. Damaged frames, other sequence numbers and
/// `BadFrame` answers are skipped; a try ends at its timeout or at a
/// `BadFrame` answer.
pub struct Link<T> {
    transport: T,
    settings: LinkSettings,
    reader: FrameReader,
    next_sequence: u32,
    stats: LinkStats,
}

impl<T: Transport> Link<T> {
    /// A link over `transport`.
    pub fn new(transport: T, settings: LinkSettings) -> Self {
        Link {
            transport,
            settings,
            reader: FrameReader::new(),
            next_sequence: 1,
            stats: LinkStats::default(),
        }
    }

    /// What the link has recovered from so far.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// The transport, e.g. to change its faults.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }

    /// Sends `request` under a fresh sequence number (its own is replaced)
    /// and returns the device's response.
    pub fn exchange(&mut self, request: &Request<'_>) -> Result<Response, LinkError> {
        let sequence = self.next_sequence;
        self.next_sequence = self.next_sequence.wrapping_add(1).max(1);
        let request = Request {
            sequence,
            ..request.clone()
        };
        let mut frame = [0u8; MAX_FRAME + 1];
        frame[0] = DELIMITER;
        let len = encode_request(&request, &mut frame[1..]).map_err(LinkError::Frame)?;
        for try_index in 0..self.settings.tries {
            if try_index > 0 {
                self.stats.retries += 1;
            }
            self.transport.send(&frame[..1 + len])?;
            if let Some(response) = self.await_response(sequence)? {
                self.stats.exchanges += 1;
                return Ok(response);
            }
        }
        Err(LinkError::NoResponse {
            tries: self.settings.tries,
            timeout: self.settings.timeout,
        })
    }

    /// The response to `sequence`, or `None` at the timeout or a
    /// `BadFrame` answer (the request should be sent again).
    fn await_response(&mut self, sequence: u32) -> Result<Option<Response>, LinkError> {
        let deadline = Instant::now() + self.settings.timeout;
        while let Some(byte) = self.transport.receive(deadline)? {
            let Some(frame) = self.reader.push(byte) else {
                continue;
            };
            match frame.and_then(decode_response) {
                Err(_) => self.stats.rejected_frames += 1,
                Ok(response) if response.sequence == sequence => return Ok(Some(response)),
                Ok(response) if response.status == Status::BadFrame => return Ok(None),
                Ok(_) => self.stats.stale_responses += 1,
            }
        }
        Ok(None)
    }
}

impl<T: Transport + ?Sized> Transport for Box<T> {
    fn send(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        (**self).send(bytes)
    }

    fn receive(&mut self, deadline: Instant) -> Result<Option<u8>, LinkError> {
        (**self).receive(deadline)
    }
}
