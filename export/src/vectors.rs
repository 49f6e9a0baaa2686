//! Golden input/output vectors of an exported blob: `BLOB.golden.json` beside it.
//!
//! The file holds, for every network of the blob, a few held-out inputs and the
//! outputs the host runtime computed for them from that very blob (identified by
//! the CRC-32 of its payload). A runtime on another target (the firmware) runs
//! the same inputs and must reproduce the outputs: bit for bit where the kernels
//! are integer or use no libm function, within a few ulps where libm's `exp`,
//! `tanh` or `sin` differ by platform. Layout (UTF-8 JSON, numbers as shortest
//! round-trip decimals):
//!
//! ```json
//! { "format_version": 1, "blob_bytes": 8123, "payload_crc32": 305419896,
//!   "networks": [ { "name": "q", "cases": [ { "inputs": [[...12 numbers]], "outputs": [[...]] } ] } ] }
//! ```
use std::path::{Path, PathBuf};

use microvalue_runtime::Model;
use serde::{Deserialize, Serialize};

use crate::plan::Cases;
use crate::report::run_network;
use crate::{ExportError, Result};

/// Version of the golden-vector file.
pub const VECTORS_VERSION: u32 = 1;

/// One case: inputs in port order and the outputs in port order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoldenCase {
    /// Raw inputs (before the blob's normalisation), one list per input port.
    pub inputs: Vec<Vec<f32>>,
    /// Outputs, one list per output port.
    pub outputs: Vec<Vec<f32>>,
}

/// The cases of one network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoldenNetwork {
    /// The network's name in the blob.
    pub name: String,
    /// Its cases.
    pub cases: Vec<GoldenCase>,
}

/// The golden-vector file of a blob.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoldenVectors {
    /// [`VECTORS_VERSION`].
    pub format_version: u32,
    /// Length of the blob the outputs came from.
    pub blob_bytes: usize,
    /// CRC-32 of that blob's payload (header bytes 12..16).
    pub payload_crc32: u32,
    /// Every network of the blob, in blob order.
    pub networks: Vec<GoldenNetwork>,
}

/// Where the golden vectors of `blob` live: `BLOB.golden.json`.
pub fn vectors_path(blob: &Path) -> PathBuf {
    let mut name = blob.file_name().unwrap_or_default().to_os_string();
    name.push(".golden.json");
    blob.with_file_name(name)
}

fn payload_crc(blob: &[u8]) -> u32 {
    blob.get(12..16)
        .and_then(|b| <[u8; 4]>::try_from(b).ok())
        .map_or(0, u32::from_le_bytes)
}

impl GoldenVectors {
    /// Runs the first `per_network` cases of each network's `cases` on `model`
    /// (loaded from `blob`) and records inputs and outputs.
    pub fn record(
        blob: &[u8],
        model: &Model<'_>,
        cases: &[Cases],
        per_network: usize,
    ) -> Result<Self> {
        let networks = model
            .networks()
            .zip(cases)
            .map(|(network, cases)| {
                let cases = cases
                    .iter()
                    .take(per_network)
                    .map(|inputs| {
                        Ok(GoldenCase {
                            outputs: run_network(model, network.name(), inputs)?,
                            inputs: inputs.clone(),
                        })
                    })
                    .collect::<Result<_>>()?;
                Ok(GoldenNetwork {
                    name: network.name().to_owned(),
                    cases,
                })
            })
            .collect::<Result<_>>()?;
        Ok(GoldenVectors {
            format_version: VECTORS_VERSION,
            blob_bytes: blob.len(),
            payload_crc32: payload_crc(blob),
            networks,
        })
    }

    /// Reads a golden-vector file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| ExportError::io(path, e))?;
        let bad = |reason: String| ExportError::BadVectors {
            path: path.to_path_buf(),
            reason,
        };
        let vectors: GoldenVectors = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
        if vectors.format_version != VECTORS_VERSION {
            return Err(bad(format!(
                "format version {} (this build reads {VECTORS_VERSION})",
                vectors.format_version
            )));
        }
        Ok(vectors)
    }

    /// The file's text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Largest |output - golden output| when `model` (loaded from `blob`) runs
    /// every case; an error when the file belongs to another blob.
    pub fn check(&self, blob: &[u8], model: &Model<'_>) -> Result<f32> {
        if self.blob_bytes != blob.len() || self.payload_crc32 != payload_crc(blob) {
            return Err(ExportError::BadOption(
                "these golden vectors belong to another blob".into(),
            ));
        }
        let mut worst = 0.0f32;
        for network in &self.networks {
            for case in &network.cases {
                let outputs = run_network(model, &network.name, &case.inputs)?;
                for (got, want) in outputs.iter().flatten().zip(case.outputs.iter().flatten()) {
                    worst = worst.max((got - want).abs());
                }
            }
        }
        Ok(worst)
    }
}
