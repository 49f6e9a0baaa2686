//! `Model::from_bytes` on arbitrary bytes, twice: as given (the header
//! checks) and behind a valid header and CRC-32 (the payload decoder and
//! validator). A model that loads is run, and its controller, if it has one,
//! acts towards a goal and on a task; nothing may panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use microvalue_runtime::control::{
    required_scratch, BlobController, Controller, DvfReward, Objective,
};
use microvalue_runtime::format::{FORMAT_VERSION, HEADER_LEN, MAGIC};
use microvalue_runtime::task::TaskExpr;
use microvalue_runtime::Model;

fuzz_target!(|data: &[u8]| {
    load_and_run(data);
    load_and_run(&framed(data));
});

/// `payload` behind a version-4 header (FORMAT.md: magic, version, flags, length, CRC-32).
fn framed(payload: &[u8]) -> Vec<u8> {
    let mut blob = Vec::with_capacity(HEADER_LEN + payload.len());
    blob.extend_from_slice(&MAGIC);
    blob.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    blob.extend_from_slice(&[0, 0]);
    blob.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    blob.extend_from_slice(&microvalue_runtime::crc32(payload).to_le_bytes());
    blob.extend_from_slice(payload);
    blob
}

fn load_and_run(blob: &[u8]) {
    let Ok(model) = Model::from_bytes(blob) else {
        return;
    };
    let mut scratch = vec![0u8; model.scratch_len()];
    for network in model.networks() {
        let mut executor = network
            .executor(&mut scratch)
            .expect("the model's scratch length fits every network");
        for port in 0..network.input_count() {
            let len = network.input_len(port).expect("port exists");
            // May fail only when normalisation overflows: a typed error.
            let _ = executor.set_input(port, &vec![0.5; len]);
        }
        executor.run().expect("a validated network runs");
        for port in 0..network.output_count() {
            let mut out = vec![0.0; network.output_len(port).expect("port exists")];
            let _ = executor.read_output(port, &mut out);
        }
    }
    act(&model);
}

/// The model's controller, if any, acts once towards a goal and once on a
/// task: an action from the table or a typed error.
fn act(model: &Model<'_>) {
    let Ok(needed) = required_scratch(model) else {
        return;
    };
    let mut scratch = vec![0u8; needed];
    let task = TaskExpr::parse("(A | B) & !C").expect("a valid task");
    let observation = [0.05, -0.1, 0.15, 0.0, 0.0, 0.0];
    for objective in [Objective::Goal(&[0.1, 0.0, 0.1]), Objective::Task(&task)] {
        let acted = BlobController::new(model, &mut scratch, DvfReward::Dense)
            .and_then(|mut c| c.act(&observation, objective, 7));
        if let Ok(action) = acted {
            assert!(action.index < model.actions().len(), "an action of the table");
        }
    }
}
