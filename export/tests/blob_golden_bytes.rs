//! Pins model-blob format version 6 byte for byte (runtime/src/FORMAT.md).

use microvalue_export::blob::{
    BlobBuilder, BlobMetadata, ControllerSpec, DvfSpec, NetworkBuilder, WvfSpec,
};
use microvalue_runtime::format::{ControllerDesc, Element, Head, Prediction, Region, SchedulePair};
use microvalue_runtime::Model;

/// The smallest blob that has every section: one network `q` computing
/// `y = 1.0 x0 - 2.0 x1 + 0.5` with input normalisation, a one-step
/// schedule, two one-dimensional actions, one goal, one region and no
/// controller.
fn tiny_blob() -> Vec<u8> {
    let mut net = NetworkBuilder::new("q");
    let x = net.buffer(2, Element::F32).unwrap();
    let y = net.f32_buffer(1).unwrap();
    net.input(x, Some((&[1.0, 0.0], &[0.5, 1.0]))).output(y);
    net.dense_f32(x, y, &[1.0, -2.0], &[0.5]).unwrap();
    let metadata = BlobMetadata {
        gamma: 0.5,
        observation_dim: 2,
        action_dim: 1,
        goal_dim: 1,
        goal_in_observation: vec![1],
        success_distance: 0.25,
        producer: "t".to_owned(),
        dataset_digest: [7; 32],
    };
    BlobBuilder::new(metadata)
        .network(net)
        .schedule(&[SchedulePair {
            timestep: 7,
            abar_t: 0.25,
            abar_prev: 1.0,
        }])
        .actions(&[-1.0, 1.0])
        .goals(&[2.0])
        .regions(&[Region {
            name: b'A',
            centre: [0.0].into(),
            radius: 0.5,
        }])
        .build()
        .unwrap()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The bytes, annotated field by field as FORMAT.md describes them.
const TINY_BLOB: &[&str] = &[
    // header: magic, version 6, flags 0, payload length 133, CRC-32
    "4d56424c",
    "0600",
    "0000",
    "85000000",
    "01b3ab2e",
    // metadata: gamma 0.5, dims 2 1 1 (varints), goal_in_observation [1],
    // success_distance 0.25, producer "t", digest 32 x 07
    "0000003f",
    "02",
    "01",
    "01",
    "0101",
    "0000803e",
    "0174",
    "0707070707070707070707070707070707070707070707070707070707070707",
    // networks: 1; name "q"; buffers: 2 x (len varint, element 0 = F32)
    "01",
    "0171",
    "02",
    "0200",
    "0100",
    // inputs: 1; buffer 0, offset [1, 0], scale [0.5, 1]; outputs: [1]
    "01",
    "00",
    "080000803f00000000",
    "080000003f0000803f",
    "0101",
    // ops: 18 bytes: Dense(0) in 0 out 1 F32(0) weights [1, -2] bias [0.5]; op_count 1
    "12",
    "00",
    "00",
    "01",
    "00",
    "080000803f000000c0",
    "040000003f",
    "01",
    // schedule: 1 step, timestep 7 (varint), abar (0.25, 1.0)
    "01",
    "07",
    "0000803e",
    "0000803f",
    // actions [-1, 1], goals [2]
    "08000080bf0000803f",
    "0400000040",
    // regions: 1; 'A', centre [0] (length 1, then the f32), radius 0.5
    "01",
    "41",
    "0100000000",
    "0000003f",
    // controller: 0 = None
    "00",
];

#[test]
fn tiny_blob_bytes_are_pinned() {
    assert_eq!(hex(&tiny_blob()), TINY_BLOB.concat());
}

#[test]
fn tiny_blob_reads_back() {
    let blob = tiny_blob();
    let model = Model::from_bytes(&blob).unwrap();
    let meta = model.metadata();
    assert_eq!(
        (meta.gamma, meta.producer, meta.dataset_digest),
        (0.5, "t", [7; 32])
    );
    assert_eq!(model.schedule().len(), 1);
    assert_eq!(model.actions().len(), 2);
    assert_eq!(model.goals().get(0).unwrap().collect::<Vec<_>>(), vec![2.0]);
    assert_eq!(model.region('A').map(|r| r.radius), Some(0.5));
    assert_eq!(model.scratch_len(), 12);
    let network = model.network("q").unwrap();
    let mut scratch = [0u8; 12];
    let mut executor = network.executor(&mut scratch).unwrap();
    // Normalised input ((3 - 1) 0.5, (1 - 0) 1) = (1, 1): y = 1 - 2 + 0.5.
    executor.set_input(0, &[3.0, 1.0]).unwrap();
    executor.run().unwrap();
    let mut y = [0.0f32];
    executor.read_output(0, &mut y).unwrap();
    assert_eq!(y, [-0.5]);
}

/// The controller section's encoding, field by field.
#[test]
fn controller_bytes_are_pinned() {
    let wvf = ControllerSpec::Wvf(WvfSpec {
        q: "q".to_owned(),
        heads: vec![Head::Region(b'A'), Head::Sup, Head::Inf, Head::Reach],
        behaviour: Some(("b".to_owned(), 0.5)),
    });
    let wvf_bytes = [
        "01",       // variant 1 = Wvf
        "0171",     // q "q"
        "04",       // 4 heads
        "0141",     // Region 'A'
        "02",       // Sup
        "03",       // Inf
        "00",       // Reach
        "0162",     // behaviour "b"
        "0000003f", // tau 0.5
    ];
    let dvf = ControllerSpec::Dvf(DvfSpec {
        condition: "c".to_owned(),
        timestep: "t".to_owned(),
        denoiser: "d".to_owned(),
        prediction: Prediction::Velocity,
        uses_goal: true,
        reward: None,
        samples: 8,
        behaviour_goals: 2,
        context: 4,
        position_low: vec![-1.0, 0.0, 0.5],
        position_high: vec![1.0, 2.0, 0.5],
        explore: 0.0,
    });
    let dvf_bytes = [
        "02", // variant 2 = Dvf
        "0163",
        "0174",
        "0164",                       // names "c", "t", "d"
        "01",                         // prediction Velocity
        "01",                         // uses_goal
        "00",                         // reward ""
        "08",                         // samples 8
        "02",                         // behaviour_goals 2
        "04",                         // context 4
        "03000080bf000000000000003f", // position_low: 3 values (-1, 0, 0.5)
        "030000803f000000400000003f", // position_high: 3 values (1, 2, 0.5)
        "00000000",                   // explore 0
    ];
    for (spec, want) in [(wvf, &wvf_bytes[..]), (dvf, &dvf_bytes[..])] {
        let desc: ControllerDesc<'_> = spec.desc().unwrap();
        assert_eq!(hex(&postcard::to_allocvec(&desc).unwrap()), want.concat());
    }
}

#[test]
fn header_checksum_is_crc32_of_the_payload() {
    let blob = tiny_blob();
    let stored = u32::from_le_bytes(blob[12..16].try_into().unwrap());
    assert_eq!(stored, microvalue_runtime::crc32(&blob[16..]));
}

#[test]
fn default_action_table_is_the_27_points_of_the_cube() {
    let table = microvalue_export::blob::default_action_table();
    assert_eq!(table.len(), 27 * 3);
    assert_eq!(&table[..3], &[-1.0, -1.0, -1.0]);
    assert_eq!(&table[13 * 3..14 * 3], &[0.0, 0.0, 0.0]);
    assert!(table.iter().all(|v| [-1.0, 0.0, 1.0].contains(v)));
}
