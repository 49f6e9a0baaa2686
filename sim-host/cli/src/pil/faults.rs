//! Fault injection for the link's tests: a [`Transport`] that damages the
//! frames passing through it, in either direction, as a plan says.
use std::collections::VecDeque;
use std::time::Instant;

use microvalue_runtime::wire::DELIMITER;

use super::link::{LinkError, Transport};

/// What happens to one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// Delivered as it is.
    None,
    /// One bit in the middle is flipped.
    Corrupt,
    /// Only the first half arrives, without its delimiter.
    Truncate,
    /// Delivered twice.
    Duplicate,
    /// Lost.
    Drop,
}

impl Fault {
    /// The bytes delivered for `frame` (delimiter included).
    fn apply(self, frame: &[u8]) -> Vec<u8> {
        match self {
            Fault::None => frame.to_vec(),
            Fault::Corrupt => {
                let mut damaged = frame.to_vec();
                let middle = frame.len() / 2;
                damaged[middle] ^= 0x10;
                damaged
            }
            Fault::Truncate => frame[..frame.len() / 2].to_vec(),
            Fault::Duplicate => [frame, frame].concat(),
            Fault::Drop => Vec::new(),
        }
    }
}

/// Wraps a transport; the n-th request try sent (one `send`) suffers the
/// n-th fault of `to_device`, the n-th frame received the n-th of
/// `from_device`; once a plan is used up, frames pass unharmed.
pub struct FaultyTransport<T> {
    inner: T,
    to_device: VecDeque<Fault>,
    from_device: VecDeque<Fault>,
    incoming: Vec<u8>,
    delivered: VecDeque<u8>,
}

impl<T> FaultyTransport<T> {
    /// `inner` with no faults planned.
    pub fn new(inner: T) -> Self {
        FaultyTransport {
            inner,
            to_device: VecDeque::new(),
            from_device: VecDeque::new(),
            incoming: Vec::new(),
            delivered: VecDeque::new(),
        }
    }

    /// Plans faults for the next frames in each direction.
    pub fn plan(&mut self, to_device: &[Fault], from_device: &[Fault]) {
        self.to_device.extend(to_device);
        self.from_device.extend(from_device);
    }
}

impl<T: Transport> Transport for FaultyTransport<T> {
    fn send(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        let fault = self.to_device.pop_front().unwrap_or(Fault::None);
        // The link sends a lone delimiter, then the frame: damage the frame.
        let (lead, frame) = match bytes.split_first() {
            Some((&DELIMITER, frame)) => (&bytes[..1], frame),
            _ => (&bytes[..0], bytes),
        };
        let mut damaged = lead.to_vec();
        damaged.extend(fault.apply(frame));
        if damaged.is_empty() {
            return Ok(());
        }
        self.inner.send(&damaged)
    }

    fn receive(&mut self, deadline: Instant) -> Result<Option<u8>, LinkError> {
        loop {
            if let Some(byte) = self.delivered.pop_front() {
                return Ok(Some(byte));
            }
            let Some(byte) = self.inner.receive(deadline)? else {
                return Ok(None);
            };
            self.incoming.push(byte);
            if byte == DELIMITER {
                let fault = self.from_device.pop_front().unwrap_or(Fault::None);
                self.delivered.extend(fault.apply(&self.incoming));
                self.incoming.clear();
            }
        }
    }
}
