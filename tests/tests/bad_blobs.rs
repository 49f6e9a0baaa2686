//! Bad blobs and bad inputs give typed errors, never a panic.

use microvalue_export::blob::{
    encode_payload, frame_payload, BlobBuilder, BlobError, BlobMetadata, ControllerSpec, DvfSpec,
    NetworkBuilder, W8A8Layer, WvfSpec,
};
use microvalue_export::golden::mixed_model;
use microvalue_runtime::format::{
    Head, Op, Prediction, Region, SchedulePair, FORMAT_VERSION, MAX_GOALS, MAX_NETWORKS,
    MAX_TIMESTEPS,
};
use microvalue_runtime::{Capacity, Error, Invalid, Model, Section};

fn metadata() -> BlobMetadata {
    BlobMetadata {
        gamma: 0.95,
        observation_dim: 3,
        action_dim: 3,
        goal_dim: 3,
        goal_in_observation: vec![0, 1, 2],
        success_distance: 0.05,
        producer: "bad-blob tests".to_owned(),
        dataset_digest: [0; 32],
    }
}

/// A valid network `q`: 3 inputs, 2 outputs, one f32 dense layer.
fn small_network(name: &str) -> NetworkBuilder {
    let mut net = NetworkBuilder::new(name);
    let x = net.f32_buffer(3).unwrap();
    let y = net.f32_buffer(2).unwrap();
    net.input(x, None).output(y);
    net.dense_f32(x, y, &[0.5; 6], &[0.0; 2]).unwrap();
    net
}

fn small_blob() -> Vec<u8> {
    BlobBuilder::new(metadata())
        .network(small_network("q"))
        .build()
        .unwrap()
}

/// The runtime error a builder reports for a blob that does not load.
fn load_error(builder: BlobBuilder) -> Error {
    match builder.build() {
        Err(BlobError::Invalid(error)) => error,
        other => panic!("expected a load error, got {other:?}"),
    }
}

fn op_error(reason: Invalid) -> Error {
    Error::Invalid {
        section: Section::Op { network: 0, op: 0 },
        reason,
    }
}

#[test]
fn header_errors_are_reported() {
    let blob = small_blob();
    assert_eq!(
        Model::from_bytes(&[]).unwrap_err(),
        Error::Truncated {
            needed: 16,
            found: 0
        }
    );
    let mut bad_magic = blob.clone();
    bad_magic[0] = b'X';
    assert!(matches!(
        Model::from_bytes(&bad_magic),
        Err(Error::BadMagic { found }) if &found == b"XVBL"
    ));
    for old_or_new in [5, 7] {
        let mut version = blob.clone();
        version[4] = old_or_new;
        assert_eq!(
            Model::from_bytes(&version).unwrap_err(),
            Error::UnsupportedVersion {
                found: u16::from(old_or_new),
                supported: FORMAT_VERSION
            }
        );
    }
    let mut flags = blob.clone();
    flags[6] = 1;
    assert_eq!(
        Model::from_bytes(&flags).unwrap_err(),
        Error::Malformed {
            section: Section::Header
        }
    );
    assert!(matches!(
        Model::from_bytes(&blob[..blob.len() - 1]),
        Err(Error::Truncated { .. })
    ));
    let mut longer = blob.clone();
    longer.push(0);
    assert!(matches!(
        Model::from_bytes(&longer),
        Err(Error::TrailingBytes { .. })
    ));
    let mut damaged = blob.clone();
    *damaged.last_mut().unwrap() ^= 0x40;
    assert!(matches!(
        Model::from_bytes(&damaged),
        Err(Error::ChecksumMismatch { .. })
    ));
}

#[test]
fn inconsistent_model_tables_are_reported() {
    let section_error = |section, reason| Error::Invalid { section, reason };
    let gamma_one = BlobMetadata {
        gamma: 1.0,
        ..metadata()
    };
    let builder = BlobBuilder::new(gamma_one).network(small_network("q"));
    assert_eq!(
        load_error(builder),
        section_error(Section::Metadata, Invalid::BadValue)
    );
    // The achieved goal must lie inside the observation (3 values), a reached goal needs a
    // positive radius, and the goal's indices must be goal_dim of them.
    for (goal_in_observation, success_distance, reason) in [
        (vec![0, 1, 3], 0.05, Invalid::BadValue),
        (vec![0, 1, 2], 0.0, Invalid::BadValue),
        (
            vec![0, 1],
            0.05,
            Invalid::LengthMismatch {
                expected: 3,
                found: 2,
            },
        ),
    ] {
        let meta = BlobMetadata {
            goal_in_observation,
            success_distance,
            ..metadata()
        };
        let builder = BlobBuilder::new(meta).network(small_network("q"));
        assert_eq!(
            load_error(builder),
            section_error(Section::Metadata, reason)
        );
    }
    let pair = SchedulePair {
        timestep: 9,
        abar_t: 0.9,
        abar_prev: 0.5,
    };
    let increasing = [step(10, 0.5, 0.5), step(20, 0.5, 1.0)];
    for schedule in [&[pair][..], &increasing] {
        let builder = BlobBuilder::new(metadata())
            .network(small_network("q"))
            .schedule(schedule);
        assert_eq!(
            load_error(builder),
            section_error(Section::Schedule, Invalid::BadValue)
        );
    }
    // A timestep past the diffusion steps the trainer accepts.
    let builder = BlobBuilder::new(metadata())
        .network(small_network("q"))
        .schedule(&[step(65535, 0.5, 1.0)]);
    assert_eq!(
        load_error(builder),
        section_error(
            Section::Schedule,
            Invalid::OutsideCapacity {
                capacity: Capacity::Timestep,
                found: 65535
            }
        )
    );
    assert_eq!(
        Invalid::OutsideCapacity {
            capacity: Capacity::Timestep,
            found: 65535
        }
        .to_string(),
        format!(
            "a schedule timestep is 65535; the format allows 0 to {}",
            MAX_TIMESTEPS - 1
        )
    );
    let builder = BlobBuilder::new(metadata())
        .network(small_network("q"))
        .actions(&[1.0, 0.0]);
    assert!(matches!(
        load_error(builder),
        Error::Invalid {
            section: Section::Actions,
            reason: Invalid::LengthMismatch { .. }
        }
    ));
    let region = Region {
        name: b'A',
        centre: [0.0; 3].into(),
        radius: 0.05,
    };
    let builder = BlobBuilder::new(metadata())
        .network(small_network("q"))
        .regions(&[region.clone(), region]);
    assert_eq!(
        load_error(builder),
        section_error(Section::Regions, Invalid::DuplicateName)
    );
    let flat = Region {
        name: b'B',
        centre: [0.0; 2].into(),
        radius: 0.05,
    };
    let builder = BlobBuilder::new(metadata())
        .network(small_network("q"))
        .regions(&[flat]);
    assert_eq!(
        load_error(builder),
        section_error(
            Section::Regions,
            Invalid::LengthMismatch {
                expected: 3,
                found: 2
            }
        )
    );
    let builder = BlobBuilder::new(metadata())
        .network(small_network("q"))
        .network(small_network("q"));
    assert_eq!(
        load_error(builder),
        section_error(Section::Network(1), Invalid::DuplicateName)
    );
    let too_many = (0..=MAX_NETWORKS).fold(BlobBuilder::new(metadata()), |b, i| {
        b.network(small_network(&format!("n{i}")))
    });
    assert!(matches!(
        too_many.build(),
        Err(BlobError::Capacity {
            what: "networks",
            ..
        })
    ));
}

#[test]
fn inconsistent_ops_are_reported() {
    let with = |build: &dyn Fn(&mut NetworkBuilder, u8, u8)| {
        let mut net = NetworkBuilder::new("q");
        let x = net.f32_buffer(3).unwrap();
        let y = net.f32_buffer(2).unwrap();
        net.input(x, None).output(y);
        build(&mut net, x, y);
        load_error(BlobBuilder::new(metadata()).network(net))
    };
    assert_eq!(
        with(&|net, x, y| {
            net.dense_f32(x, y, &[0.5; 5], &[0.0; 2]).unwrap();
        }),
        op_error(Invalid::LengthMismatch {
            expected: 24,
            found: 20
        })
    );
    assert_eq!(
        with(&|net, x, _| {
            net.dense_f32(x, x, &[0.5; 9], &[0.0; 3]).unwrap();
        }),
        op_error(Invalid::Aliasing { buffer: 0 })
    );
    assert_eq!(
        with(&|net, x, _| {
            net.dense_f32(x, 9, &[0.5; 6], &[0.0; 2]).unwrap();
        }),
        op_error(Invalid::NoSuchBuffer { buffer: 9 })
    );
    assert_eq!(
        with(&|net, x, y| {
            net.op(&Op::Quantize {
                input: x,
                output: y,
            })
            .unwrap();
        }),
        op_error(Invalid::WrongElementType { buffer: 1 })
    );
    assert_eq!(
        with(&|net, x, y| {
            net.dense_f32(x, y, &[f32::NAN; 6], &[0.0; 2]).unwrap();
        }),
        op_error(Invalid::BadValue)
    );
    assert_eq!(
        with(&|net, x, y| {
            net.op(&Op::Copy {
                input: x,
                output: y,
            })
            .unwrap();
        }),
        op_error(Invalid::LengthMismatch {
            expected: 3,
            found: 2
        })
    );
}

fn step(timestep: u16, abar_t: f32, abar_prev: f32) -> SchedulePair {
    SchedulePair {
        timestep,
        abar_t,
        abar_prev,
    }
}

/// A network `name` of one f32 dense layer from `inputs` to `output` values,
/// with one input buffer per entry of `inputs`.
fn dense_network(name: &str, inputs: &[u16], output: u16) -> NetworkBuilder {
    let mut net = NetworkBuilder::new(name);
    let buffers: Vec<u8> = inputs
        .iter()
        .map(|&len| net.f32_buffer(len).unwrap())
        .collect();
    let y = net.f32_buffer(output).unwrap();
    for &x in &buffers {
        net.input(x, None);
    }
    net.output(y);
    let n_in = usize::from(inputs[0]);
    let n_out = usize::from(output);
    net.dense_f32(buffers[0], y, &vec![0.1; n_in * n_out], &vec![0.0; n_out])
        .unwrap();
    net
}

fn wvf_spec() -> WvfSpec {
    WvfSpec {
        q: "q".to_owned(),
        heads: vec![Head::Region(b'A'), Head::Sup, Head::Inf],
        behaviour: Some(("behaviour".to_owned(), 0.3)),
    }
}

/// A WVF blob: observation 3, 27 actions, three heads, a behaviour network.
fn wvf_builder(spec: WvfSpec, q_outputs: u16) -> BlobBuilder {
    BlobBuilder::new(metadata())
        .network(dense_network("q", &[9], q_outputs))
        .network(dense_network("behaviour", &[9], 27))
        .goals(&[0.0, 0.0, 0.0])
        .controller(ControllerSpec::Wvf(spec))
}

fn dvf_spec() -> DvfSpec {
    DvfSpec {
        condition: "condition".to_owned(),
        timestep: "timestep".to_owned(),
        denoiser: "denoiser".to_owned(),
        prediction: Prediction::Velocity,
        uses_goal: true,
        reward: Some("reward".to_owned()),
        samples: 4,
        behaviour_goals: 1,
        context: 1,
        position_low: [-0.5, -0.5, 0.0].to_vec(),
        position_high: [0.5, 0.5, 0.5].to_vec(),
        explore: 0.0,
    }
}

/// A DVF blob: observation 3, context 1 (condition of 3 x 2 + 3 + 4), width 2.
fn dvf_builder(spec: DvfSpec, condition_inputs: u16) -> BlobBuilder {
    BlobBuilder::new(metadata())
        .network(dense_network("condition", &[condition_inputs], 2))
        .network(dense_network("timestep", &[1], 2))
        .network(dense_network("denoiser", &[3, 2, 2], 3))
        .network(dense_network("reward", &[6], 1))
        .schedule(&[step(99, 0.01, 0.5), step(49, 0.5, 1.0)])
        .controller(ControllerSpec::Dvf(spec))
}

#[test]
fn valid_controllers_load() {
    let wvf = wvf_builder(wvf_spec(), 81).build().unwrap();
    assert!(Model::from_bytes(&wvf).is_ok());
    let dvf = dvf_builder(dvf_spec(), 13).build().unwrap();
    assert!(Model::from_bytes(&dvf).is_ok());
}

#[test]
fn inconsistent_wvf_controllers_are_reported() {
    let controller = |reason| Error::Invalid {
        section: Section::Controller,
        reason,
    };
    let cases: Vec<(BlobBuilder, Invalid)> = vec![
        (
            wvf_builder(
                WvfSpec {
                    q: "nope".to_owned(),
                    ..wvf_spec()
                },
                81,
            ),
            Invalid::NoSuchNetwork,
        ),
        (
            // One goal over the capacity: each costs a `q` pass per control step.
            wvf_builder(wvf_spec(), 81).goals(&vec![0.0; 3 * (MAX_GOALS + 1)]),
            Invalid::OutsideCapacity {
                capacity: Capacity::Goals,
                found: MAX_GOALS as u32 + 1,
            },
        ),
        (
            wvf_builder(wvf_spec(), 80),
            Invalid::LengthMismatch {
                expected: 81,
                found: 80,
            },
        ),
        (
            wvf_builder(
                WvfSpec {
                    heads: vec![],
                    ..wvf_spec()
                },
                81,
            ),
            Invalid::Empty,
        ),
        (
            wvf_builder(
                WvfSpec {
                    heads: vec![Head::Sup, Head::Reach, Head::Sup],
                    ..wvf_spec()
                },
                81,
            ),
            Invalid::DuplicateName,
        ),
        (
            wvf_builder(
                WvfSpec {
                    heads: vec![Head::Region(b'a'), Head::Sup, Head::Inf],
                    ..wvf_spec()
                },
                81,
            ),
            Invalid::BadValue,
        ),
        (
            wvf_builder(
                WvfSpec {
                    behaviour: Some(("behaviour".to_owned(), 1.5)),
                    ..wvf_spec()
                },
                81,
            ),
            Invalid::BadValue,
        ),
        (
            wvf_builder(
                WvfSpec {
                    behaviour: Some(("q".to_owned(), 0.3)),
                    ..wvf_spec()
                },
                81,
            ),
            Invalid::DuplicateName,
        ),
        (wvf_builder(wvf_spec(), 81).actions(&[]), Invalid::Empty),
        (
            // A 2-D goal: `q` reads observation 3 + 2 x 2 values, not the 3-D goal's 9.
            BlobBuilder::new(BlobMetadata {
                goal_dim: 2,
                goal_in_observation: vec![0, 1],
                ..metadata()
            })
            .network(dense_network("q", &[9], 81))
            .controller(ControllerSpec::Wvf(WvfSpec {
                behaviour: None,
                ..wvf_spec()
            })),
            Invalid::LengthMismatch {
                expected: 7,
                found: 9,
            },
        ),
    ];
    for (i, (builder, reason)) in cases.into_iter().enumerate() {
        assert_eq!(load_error(builder), controller(reason), "case {i}");
    }
}

#[test]
fn inconsistent_dvf_controllers_are_reported() {
    let controller = |reason| Error::Invalid {
        section: Section::Controller,
        reason,
    };
    let cases: Vec<(BlobBuilder, Invalid)> = vec![
        (
            // A condition without the goal slots (before format version 3).
            dvf_builder(dvf_spec(), 9),
            Invalid::LengthMismatch {
                expected: 13,
                found: 9,
            },
        ),
        (dvf_builder(dvf_spec(), 13).schedule(&[]), Invalid::Empty),
        (
            dvf_builder(
                DvfSpec {
                    samples: 0,
                    ..dvf_spec()
                },
                13,
            ),
            Invalid::OutsideCapacity {
                capacity: Capacity::Samples,
                found: 0,
            },
        ),
        (
            dvf_builder(
                DvfSpec {
                    samples: 33,
                    ..dvf_spec()
                },
                13,
            ),
            Invalid::OutsideCapacity {
                capacity: Capacity::Samples,
                found: 33,
            },
        ),
        (
            dvf_builder(
                DvfSpec {
                    behaviour_goals: 0,
                    ..dvf_spec()
                },
                13,
            ),
            Invalid::OutsideCapacity {
                capacity: Capacity::BehaviourGoals,
                found: 0,
            },
        ),
        (
            dvf_builder(
                DvfSpec {
                    context: 9,
                    ..dvf_spec()
                },
                30,
            ),
            Invalid::OutsideCapacity {
                capacity: Capacity::Context,
                found: 9,
            },
        ),
        (
            dvf_builder(
                DvfSpec {
                    timestep: "condition".to_owned(),
                    ..dvf_spec()
                },
                13,
            ),
            Invalid::DuplicateName,
        ),
        (
            dvf_builder(
                DvfSpec {
                    reward: Some("missing".to_owned()),
                    ..dvf_spec()
                },
                13,
            ),
            Invalid::NoSuchNetwork,
        ),
        (
            dvf_builder(
                DvfSpec {
                    position_high: [0.5, -0.5, 0.5].to_vec(),
                    ..dvf_spec()
                },
                13,
            ),
            Invalid::BadValue,
        ),
        (
            dvf_builder(
                DvfSpec {
                    explore: f32::NAN,
                    ..dvf_spec()
                },
                13,
            ),
            Invalid::BadValue,
        ),
        (
            BlobBuilder::new(metadata())
                .network(dense_network("condition", &[13], 2))
                .network(dense_network("timestep", &[1], 2))
                .network(dense_network("denoiser", &[3, 2], 3))
                .schedule(&[step(99, 0.5, 1.0)])
                .controller(ControllerSpec::Dvf(DvfSpec {
                    reward: None,
                    ..dvf_spec()
                })),
            Invalid::MissingPort {
                needed: 3,
                found: 2,
            },
        ),
    ];
    for (i, (builder, reason)) in cases.into_iter().enumerate() {
        assert_eq!(load_error(builder), controller(reason), "case {i}");
    }
}

fn integer_layer(weight: i8, bias: i32) -> W8A8Layer {
    W8A8Layer {
        weights: vec![weight; 6],
        bias: vec![bias; 2],
        multipliers: vec![1 << 30; 2],
        shifts: vec![-3; 2],
        activation_min: -128,
        activation_max: 127,
    }
}

fn integer_error(layer: &W8A8Layer) -> Error {
    let mut net = NetworkBuilder::new("q");
    let x = net.f32_buffer(3).unwrap();
    let q = net.i8_buffer(3, 0.1, 0).unwrap();
    let y = net.i8_buffer(2, 0.1, 0).unwrap();
    net.input(x, None).output(y);
    net.op(&Op::Quantize {
        input: x,
        output: q,
    })
    .unwrap();
    net.dense_w8a8(q, y, layer).unwrap();
    match BlobBuilder::new(metadata()).network(net).build() {
        Err(BlobError::Invalid(error)) => error,
        other => panic!("expected a load error, got {other:?}"),
    }
}

#[test]
fn integer_layers_out_of_range_are_reported() {
    let op1 = |reason| Error::Invalid {
        section: Section::Op { network: 0, op: 1 },
        reason,
    };
    assert_eq!(
        integer_error(&integer_layer(-128, 0)),
        op1(Invalid::OutOfRange)
    );
    assert_eq!(
        integer_error(&integer_layer(1, i32::MAX - 1000)),
        op1(Invalid::AccumulatorOverflow)
    );
    let mut shifted = integer_layer(1, 0);
    shifted.shifts[1] = 31;
    assert_eq!(integer_error(&shifted), op1(Invalid::OutOfRange));
}

#[test]
fn trailing_bytes_after_the_ops_are_reported() {
    let blob = small_blob();
    let model = Model::from_bytes(&blob).unwrap();
    let mut ops = model.payload().networks[0].ops.to_vec();
    ops.push(0);
    let mut payload = model.payload().clone();
    payload.networks[0].ops = &ops;
    let error = Model::from_bytes(&encode_payload(&payload).unwrap()).unwrap_err();
    assert_eq!(
        error,
        Error::Malformed {
            section: Section::Network(0)
        }
    );
}

#[test]
fn bad_calls_after_loading_are_reported() {
    let blob = small_blob();
    let model = Model::from_bytes(&blob).unwrap();
    assert_eq!(model.network("nope").unwrap_err(), Error::NoSuchNetwork);
    let network = model.network("q").unwrap();
    let mut small = [0u8; 8];
    assert_eq!(
        network.executor(&mut small).err(),
        Some(Error::ScratchTooSmall {
            needed: 20,
            available: 8
        })
    );
    let mut scratch = vec![0u8; model.scratch_len()];
    let mut executor = network.executor(&mut scratch).unwrap();
    assert_eq!(
        executor.set_input(0, &[1.0; 2]),
        Err(Error::WrongLength {
            expected: 3,
            found: 2
        })
    );
    assert_eq!(
        executor.set_input(1, &[1.0; 3]),
        Err(Error::NoSuchPort { index: 1, count: 1 })
    );
    assert_eq!(
        executor.set_input(0, &[1.0, f32::NAN, 0.0]),
        Err(Error::NonFiniteInput { position: 1 })
    );
    assert_eq!(
        executor.set_input(0, &[1.0, 0.0, f32::NEG_INFINITY]),
        Err(Error::NonFiniteInput { position: 2 })
    );
    assert_eq!(
        executor.run_ops(0..2),
        Err(Error::NoSuchOps { end: 2, count: 1 })
    );
}

#[test]
fn a_finite_input_that_overflows_when_normalised_is_out_of_range_not_non_finite() {
    let mut net = NetworkBuilder::new("q");
    let x = net.f32_buffer(3).unwrap();
    let y = net.f32_buffer(2).unwrap();
    net.input(x, Some((&[0.0; 3], &[10.0; 3]))).output(y);
    net.dense_f32(x, y, &[0.5; 6], &[0.0; 2]).unwrap();
    let blob = BlobBuilder::new(metadata()).network(net).build().unwrap();
    let model = Model::from_bytes(&blob).unwrap();
    let mut scratch = vec![0u8; model.scratch_len()];
    let mut executor = model.network("q").unwrap().executor(&mut scratch).unwrap();
    // 3e38 is a finite f32; ten times it is not.
    assert_eq!(
        executor.set_input(0, &[0.0, 3e38, 0.0]),
        Err(Error::InputOutOfRange { position: 1 })
    );
    assert_eq!(
        executor.set_input(0, &[0.0, 0.0, f32::INFINITY]),
        Err(Error::NonFiniteInput { position: 2 })
    );
    assert!(Error::InputOutOfRange { position: 1 }
        .to_string()
        .contains("outside the model's range"));
    assert_eq!(executor.set_input(0, &[0.0, 3e37, 0.0]), Ok(()));
}

#[test]
fn overflowing_outputs_are_reported() {
    let mut net = NetworkBuilder::new("q");
    let x = net.f32_buffer(3).unwrap();
    let y = net.f32_buffer(2).unwrap();
    net.input(x, None).output(y);
    net.dense_f32(x, y, &[3e38; 6], &[0.0; 2]).unwrap();
    let blob = BlobBuilder::new(metadata()).network(net).build().unwrap();
    let model = Model::from_bytes(&blob).unwrap();
    let mut scratch = vec![0u8; model.scratch_len()];
    let mut executor = model.network("q").unwrap().executor(&mut scratch).unwrap();
    executor.set_input(0, &[10.0, 10.0, 10.0]).unwrap();
    executor.run().unwrap();
    let mut out = [0.0; 2];
    assert_eq!(
        executor.read_output(0, &mut out),
        Err(Error::NonFiniteOutput { position: 0 })
    );
}

#[test]
fn error_messages_say_what_to_do() {
    let version = Error::UnsupportedVersion {
        found: 7,
        supported: 1,
    }
    .to_string();
    assert!(version.contains('7') && version.contains('1') && version.contains("re-export"));
    let scratch = Error::ScratchTooSmall {
        needed: 100,
        available: 10,
    }
    .to_string();
    assert!(scratch.contains("100") && scratch.contains("10") && scratch.contains("larger"));
    let invalid = op_error(Invalid::AccumulatorOverflow).to_string();
    assert!(invalid.contains("network 0, op 0") && invalid.contains("overflow"));
}

/// Deterministic xorshift numbers for the mutations.
struct Mutator(u64);

impl Mutator {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    /// One to four byte-level edits: flip, set, insert, delete, truncate.
    fn mutate(&mut self, bytes: &mut Vec<u8>) {
        for _ in 0..1 + self.below(4) {
            let at = self.below(bytes.len());
            match self.below(5) {
                0 => bytes[at] ^= 1 << self.below(8),
                1 => bytes[at] = self.next() as u8,
                2 => bytes.insert(at, self.next() as u8),
                3 if !bytes.is_empty() => {
                    bytes.remove(at);
                }
                _ => bytes.truncate(at),
            }
            if bytes.is_empty() {
                return;
            }
        }
    }
}

/// Runs every network of a model that loaded, on ordinary and on
/// non-finite inputs; any panic fails the test.
fn exercise(model: &Model<'_>) {
    let mut scratch = vec![0u8; model.scratch_len()];
    for network in model.networks() {
        let mut executor = network.executor(&mut scratch).unwrap();
        for fill in [0.5f32, -3.0, f32::NAN] {
            for port in 0..network.input_count() {
                let len = network.input_len(port).unwrap();
                let _ = executor.set_input(port, &vec![fill; len]);
            }
            executor.run().unwrap();
            for port in 0..network.output_count() {
                let mut out = vec![0.0; network.output_len(port).unwrap()];
                let _ = executor.read_output(port, &mut out);
            }
        }
    }
}

#[test]
fn thousands_of_mutated_blobs_never_panic() {
    let valid = mixed_model().unwrap().blob;
    let payload = &valid[16..];
    let mut mutator = Mutator(0x2545_F491_4F6C_DD1D);
    let (mut loaded, mut past_checksum) = (0, 0);
    for round in 0..4000 {
        let blob = if round % 4 == 0 {
            // Raw damage: mostly caught by the header checks and the CRC.
            let mut blob = valid.clone();
            mutator.mutate(&mut blob);
            blob
        } else {
            // Damage behind a recomputed CRC, to reach the decoder and validator.
            let mut body = payload.to_vec();
            mutator.mutate(&mut body);
            frame_payload(&body).unwrap()
        };
        match Model::from_bytes(&blob) {
            Ok(model) => {
                loaded += 1;
                exercise(&model);
            }
            Err(Error::ChecksumMismatch { .. }) => {}
            Err(_) => past_checksum += 1,
        };
    }
    // Most re-framed mutations must be rejected by decoding or validation,
    // and some (edits inside weights) must still load and run.
    assert!(
        past_checksum > 2000,
        "only {past_checksum} reached validation"
    );
    assert!(loaded > 50, "only {loaded} mutated blobs loaded");
}
