//! Damaged and poisoned datasets: every damage is refused with a typed error and never
//! panics, a number that is not finite is refused with its place and field, and the training
//! commands exit non-zero on it without writing a checkpoint.
use std::process::Command;

use microvalue_cli::commands::sweep::noisy_reach_data;
use microvalue_model::dataset::{Dataset, HEADER_LEN};
use microvalue_model::ModelError;

/// `bytes` with the header's CRC-32 recomputed over its payload, so only the checks behind the
/// checksum can refuse it.
fn with_crc(mut bytes: Vec<u8>) -> Vec<u8> {
    let crc = crc32(&bytes[HEADER_LEN..]);
    bytes[20..24].copy_from_slice(&crc.to_le_bytes());
    bytes
}

fn crc32(bytes: &[u8]) -> u32 {
    // The IEEE CRC-32 the format uses, bit by bit: independent of the implementation under test.
    let mut crc = !0u32;
    for &byte in bytes {
        crc ^= u32::from(byte);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

#[test]
fn every_truncation_is_refused() {
    let bytes = noisy_reach_data(1, 1).to_bytes();
    for len in 0..bytes.len() {
        assert!(
            Dataset::from_bytes(&bytes[..len]).is_err(),
            "a {len}-byte prefix was accepted"
        );
    }
}

#[test]
fn bit_flips_behind_a_valid_checksum_decode_or_fail_but_never_yield_a_non_finite_number() {
    let bytes = noisy_reach_data(1, 2).to_bytes();
    let mut refused = 0;
    for at in HEADER_LEN..bytes.len() {
        for bit in [0x01u8, 0x80] {
            let mut damaged = bytes.clone();
            damaged[at] ^= bit;
            match Dataset::from_bytes(&with_crc(damaged)) {
                Ok(data) => data.check().expect("an accepted dataset passes its checks"),
                Err(_) => refused += 1,
            }
        }
    }
    // Flipping the top bit of a float's exponent byte makes many of them huge or NaN.
    assert!(refused > 0);
}

#[test]
fn crafted_lengths_are_refused_without_allocating_them() {
    let bytes = noisy_reach_data(1, 3).to_bytes();
    // The header announces far more payload than there is.
    let mut long = bytes.clone();
    long[12..20].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(matches!(
        Dataset::from_bytes(&long),
        Err(ModelError::Truncated { .. })
    ));
    // The payload's first length prefix (the scenario name's) claims 2^63 bytes.
    let mut prefix = bytes[..HEADER_LEN].to_vec();
    prefix.extend_from_slice(&[0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0x7F]);
    prefix.extend_from_slice(&bytes[HEADER_LEN..]);
    let length = (prefix.len() - HEADER_LEN) as u64;
    prefix[12..20].copy_from_slice(&length.to_le_bytes());
    assert!(matches!(
        Dataset::from_bytes(&with_crc(prefix)),
        Err(ModelError::Decode(_))
    ));
}

/// Writes a value into one field of a dataset.
type Poison = fn(&mut Dataset, f32);

#[test]
fn a_non_finite_number_anywhere_is_refused_with_its_place() {
    let clean = noisy_reach_data(2, 4);
    let poisons: [(&str, Poison); 6] = [
        ("episode 1, step 3: observation[4]", |d, v| {
            d.episodes[1].steps[3].observation[4] = v
        }),
        ("episode 0, step 0: action[2]", |d, v| {
            d.episodes[0].steps[0].action[2] = v
        }),
        ("episode 1, step 2: reward[0]", |d, v| {
            d.episodes[1].steps[2].reward = v
        }),
        ("episode 0, step 1: achieved_goal[0]", |d, v| {
            d.episodes[0].steps[1].achieved_goal[0] = v
        }),
        ("episode 1: desired_goal[1]", |d, v| {
            d.episodes[1].desired_goal[1] = v
        }),
        ("metadata: success_distance[0]", |d, v| {
            d.meta.success_distance = v
        }),
    ];
    for (place, poison) in poisons {
        for value in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut data = clean.clone();
            poison(&mut data, value);
            let error = Dataset::from_bytes(&data.to_bytes()).unwrap_err();
            assert!(
                error.to_string().starts_with(&format!("{place} is ")),
                "{place}: {error}"
            );
        }
    }
}

#[test]
fn training_on_a_poisoned_dataset_fails_with_the_place_and_writes_nothing() {
    let root = std::env::temp_dir().join(format!("microvalue-poisoned-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let mut data = noisy_reach_data(2, 5);
    data.episodes[1].steps[0].observation[2] = f32::NAN;
    let path = root.join("poisoned.mvd");
    std::fs::write(&path, data.to_bytes()).unwrap();
    for (what, args) in [
        (
            "wvf",
            &["train", "wvf", "--algo", "bcq", "--steps", "10", "--quiet"][..],
        ),
        ("dvf", &["train", "dvf", "--steps", "10", "--quiet"][..]),
    ] {
        let out = root.join(what);
        let output = Command::new(env!("CARGO_BIN_EXE_microvalue"))
            .args(args)
            .arg("--data")
            .arg(&path)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{what}: trained on a NaN");
        assert!(
            stderr.contains("episode 1, step 0: observation[2] is NaN"),
            "{what}: {stderr}"
        );
        assert!(!out.exists(), "{what}: wrote {}", out.display());
    }
    std::fs::remove_dir_all(&root).unwrap();
}
