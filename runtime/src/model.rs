//! A validated model: [`Model::from_bytes`] checks a blob once, and every
//! accessor after that is infallible or fails only on the caller's arguments.

use crate::error::{Error, Result, Section};
use crate::format::{
    ControllerDesc, Metadata, Payload, Region, SchedulePair, FORMAT_VERSION, HEADER_LEN, MAGIC,
};
use crate::kernels::f32s;
use crate::network::Network;
use crate::point::{distance, Point};
use crate::validate::validate_payload;

/// A loaded model, borrowing its weights from the blob.
#[derive(Debug, Clone)]
pub struct Model<'a> {
    payload: Payload<'a>,
    scratch_len: usize,
}

/// The payload bytes of a blob after the header checks (magic, version,
/// flags, length, CRC-32).
fn payload_bytes(blob: &[u8]) -> Result<&[u8]> {
    let Some((header, payload)) = blob.split_first_chunk::<HEADER_LEN>() else {
        return Err(Error::Truncated {
            needed: HEADER_LEN,
            found: blob.len(),
        });
    };
    let [m0, m1, m2, m3, v0, v1, f0, f1, l0, l1, l2, l3, c0, c1, c2, c3] = *header;
    if [m0, m1, m2, m3] != MAGIC {
        return Err(Error::BadMagic {
            found: [m0, m1, m2, m3],
        });
    }
    let version = u16::from_le_bytes([v0, v1]);
    if version != FORMAT_VERSION {
        return Err(Error::UnsupportedVersion {
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    if [f0, f1] != [0, 0] {
        return Err(Error::Malformed {
            section: Section::Header,
        });
    }
    let declared = u32::from_le_bytes([l0, l1, l2, l3]) as usize;
    let expected = HEADER_LEN.saturating_add(declared);
    if payload.len() < declared {
        return Err(Error::Truncated {
            needed: expected,
            found: blob.len(),
        });
    }
    if payload.len() > declared {
        return Err(Error::TrailingBytes {
            expected,
            found: blob.len(),
        });
    }
    let stored = u32::from_le_bytes([c0, c1, c2, c3]);
    let computed = crate::crc32(payload);
    if stored != computed {
        return Err(Error::ChecksumMismatch { stored, computed });
    }
    Ok(payload)
}

impl<'a> Model<'a> {
    /// Checks `blob` completely and borrows it: header, checksum, every
    /// value, shape and op of every network, and the scratch it needs.
    pub fn from_bytes(blob: &'a [u8]) -> Result<Self> {
        let bytes = payload_bytes(blob)?;
        let malformed = Error::Malformed {
            section: Section::Payload,
        };
        let (payload, rest) =
            postcard::take_from_bytes::<Payload<'a>>(bytes).map_err(|_| malformed)?;
        if !rest.is_empty() {
            return Err(malformed);
        }
        let scratch_len = validate_payload(&payload)?;
        Ok(Model {
            payload,
            scratch_len,
        })
    }

    /// The decoded payload, for tools that print or rewrite a blob.
    pub fn payload(&self) -> &Payload<'a> {
        &self.payload
    }

    /// What the model is and where it came from.
    pub fn metadata(&self) -> &Metadata<'a> {
        &self.payload.metadata
    }

    /// Bytes of scratch arena that every network of the model fits in.
    pub fn scratch_len(&self) -> usize {
        self.scratch_len
    }

    /// The network called `name`.
    pub fn network(&self, name: &str) -> Result<Network<'_, 'a>> {
        self.networks()
            .find(|network| network.name() == name)
            .ok_or(Error::NoSuchNetwork)
    }

    /// All networks, in blob order.
    pub fn networks(&self) -> impl Iterator<Item = Network<'_, 'a>> + '_ {
        let descs = self.payload.networks.iter();
        descs
            .enumerate()
            .map(|(index, desc)| Network::new(desc, index as u8))
    }

    /// The DDIM sampler's steps, in the order they run (empty without a sampler).
    pub fn schedule(&self) -> &[SchedulePair] {
        &self.payload.schedule
    }

    /// The discrete action table.
    pub fn actions(&self) -> Points<'a> {
        Points::new(self.payload.actions, self.payload.metadata.action_dim)
    }

    /// The goal set.
    pub fn goals(&self) -> Points<'a> {
        Points::new(self.payload.goals, self.payload.metadata.goal_dim)
    }

    /// The target regions.
    pub fn regions(&self) -> &[Region] {
        &self.payload.regions
    }

    /// Which networks act and how (`ControllerDesc::None` for a bare set of networks).
    pub fn controller(&self) -> &ControllerDesc<'a> {
        &self.payload.controller
    }

    /// The region called `name`.
    pub fn region(&self, name: char) -> Option<&Region> {
        self.regions()
            .iter()
            .find(|region| char::from(region.name) == name)
    }
}

impl Region {
    /// Whether `point` (a goal-space point of the centre's width) lies inside the region
    /// (strictly closer than the radius).
    pub fn contains(&self, point: &[f32]) -> bool {
        distance(&self.centre, point) < self.radius
    }
}

/// A table of f32 points of one dimension (actions, goals), read in place.
#[derive(Debug, Clone, Copy)]
pub struct Points<'a> {
    bytes: &'a [u8],
    dim: usize,
}

impl<'a> Points<'a> {
    fn new(bytes: &'a [u8], dim: u16) -> Self {
        Points {
            bytes,
            dim: usize::from(dim),
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.bytes.len().checked_div(self.dim * 4).unwrap_or(0)
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Components per point.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The components of point `index`.
    pub fn get(&self, index: usize) -> Option<impl Iterator<Item = f32> + 'a> {
        let row = self.dim * 4;
        let start = index.checked_mul(row)?;
        let bytes = self.bytes.get(start..start.checked_add(row)?)?;
        Some(f32s(bytes))
    }

    /// Point `index` as a [`Point`]; `None` past the end or for tables wider than
    /// [`MAX_POINT_DIM`](crate::MAX_POINT_DIM).
    pub fn point(&self, index: usize) -> Option<Point> {
        let mut components = self.get(index)?;
        Point::from_fn(self.dim, |_| components.next().unwrap_or(0.0))
    }
}
