//! One serial firmware build serves every blob: qemu's generic loader puts
//! each blob in the firmware's blob region and the firmware validates it at
//! boot. A blob it refuses (damaged, or none in the region) is an error that
//! names the blob and carries the firmware's reason; one larger than the
//! region is refused before qemu starts.
use std::path::Path;

use microvalue_cli::pil::firmware::{
    check_blob, start_serial, StartError, BLOB_REGION_LEN, BLOB_REGION_START,
};
use microvalue_cli::pil::link::Link;
use microvalue_cli::pil::policy::InProcessPolicy;
use microvalue_model::dvf::networks::DenoiserShape;
use microvalue_runtime::control::DvfReward;
use microvalue_runtime::wire::{Request, Response, Target};
use microvalue_runtime::Error;
use microvalue_tests::controller_blobs::{dvf_blob, random_dvf, DvfActing, Mode, WvfTwin};
use microvalue_tests::pil::{
    blob_file, reacher_blob, reacher_blob_file, serial_firmware, serve, test_settings,
};

/// What a step's answer says about the controller (not its instruction
/// count, which the in-process server does not measure).
fn decision(response: &Response) -> String {
    format!(
        "{:?} {} {} {:?}",
        response.status,
        response.detail,
        response.action_index,
        response
            .action
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    )
}

/// The error of starting the serial firmware on `file`, which must fail.
fn refusal(file: &Path) -> StartError {
    start_serial(serial_firmware(), file)
        .err()
        .expect("the firmware refuses the blob")
}

#[test]
fn one_firmware_build_serves_two_blobs_at_once_each_with_its_own_controller() {
    let regions = WvfTwin::regions(5, &[64, 64], Some(0.3)).blob(Mode::W8);
    let blobs = [
        (reacher_blob_file().clone(), reacher_blob()),
        (blob_file("blobs-wvf64-w8", &regions), regions),
    ];
    // Both qemus run the one build at the same time.
    let mut served: Vec<_> = blobs
        .iter()
        .map(|(file, bytes)| {
            let link = Link::new(serve(file), test_settings());
            let host = InProcessPolicy::new(bytes.clone(), DvfReward::Dense).unwrap();
            (link, host)
        })
        .collect();
    let observation = [0.1, -0.2, 0.3, 0.0, 0.0, 0.0];
    let requests = [
        Request::new(0, 9, &observation, Target::goal(&[0.3, -0.2, 0.1]).unwrap()).unwrap(),
        Request::new(0, 9, &observation, Target::Task("(A|B)&!C")).unwrap(),
    ];
    let mut answers = [Vec::new(), Vec::new()];
    for request in &requests {
        let request = request.clone().starting_episode();
        for ((link, host), answers) in served.iter_mut().zip(&mut answers) {
            let device = decision(&link.exchange(&request).unwrap());
            assert_eq!(device, decision(&host.exchange(request.clone())));
            answers.push(device);
        }
    }
    // A reach head and region heads answer at least one of the two
    // differently: each firmware runs the blob it was given.
    assert_ne!(answers[0], answers[1]);
}

#[test]
fn the_firmware_values_a_dvfs_futures_with_each_requests_reward_as_the_host_does() {
    let shape = DenoiserShape {
        hidden: 16,
        blocks: 1,
        time_embedding: 8,
    };
    let acting = DvfActing {
        steps: 2,
        samples: 2,
        behaviour_goals: 1,
        explore: 0.0,
    };
    // The blob carries its learned reward network.
    let bytes = dvf_blob(&random_dvf(7, shape, 16), acting, Mode::W8A8);
    let file = blob_file("blobs-dvf-rewards", &bytes);
    let mut link = Link::new(serve(&file), test_settings());
    let observation = [0.1, -0.2, 0.3, 0.0, 0.0, 0.0];
    let goal = Target::goal(&[0.05, -0.1, 0.2]).unwrap();
    for reward in [DvfReward::Dense, DvfReward::Sparse, DvfReward::Learned] {
        let request = Request::new(0, 3, &observation, goal.clone())
            .unwrap()
            .valuing(reward)
            .starting_episode();
        let mut host = InProcessPolicy::new(bytes.clone(), reward).unwrap();
        let device = decision(&link.exchange(&request).unwrap());
        assert!(device.starts_with("Ok 0 "), "{reward:?}: {device}");
        assert_eq!(
            device,
            decision(&host.exchange(request.clone())),
            "{reward:?}"
        );
    }
}

#[test]
fn a_damaged_blob_is_refused_by_the_firmware_at_boot_with_its_reason() {
    let mut blob = reacher_blob();
    *blob.last_mut().unwrap() ^= 0xff;
    let file = blob_file("blobs-damaged", &blob);
    // The host's own check (what `eval --pil` does before building) agrees.
    assert!(matches!(
        check_blob(&file),
        Err(StartError::Invalid {
            error: Error::ChecksumMismatch { .. },
            ..
        })
    ));
    let error = refusal(&file);
    let message = error.to_string();
    let StartError::Refused { blob, said } = error else {
        panic!("{message}");
    };
    assert_eq!(blob, file);
    assert!(
        message.starts_with(&format!("firmware could not load {}: ", file.display())),
        "{message}"
    );
    assert!(
        said.contains(&format!("{BLOB_REGION_START:#010x}")),
        "{said}"
    );
    assert!(said.contains("CRC-32"), "{said}");
}

#[test]
fn an_empty_blob_region_is_refused_by_the_firmware_at_boot() {
    let file = blob_file("blobs-empty", &[]);
    match refusal(&file) {
        StartError::Refused { said, .. } => {
            assert!(said.contains("not a microvalue model blob"), "{said}")
        }
        other => panic!("{other}"),
    }
}

#[test]
fn a_blob_larger_than_the_region_is_refused_before_qemu_starts() {
    let file = blob_file("blobs-too-large", &vec![0; BLOB_REGION_LEN as usize + 1]);
    // No ELF at all: qemu would fail to start if it were started.
    match start_serial(Path::new("no-such-firmware.elf"), &file).err() {
        Some(StartError::TooLarge { bytes, .. }) => assert_eq!(bytes, BLOB_REGION_LEN + 1),
        Some(other) => panic!("{other}"),
        None => panic!("a blob larger than the region was started"),
    }
}
