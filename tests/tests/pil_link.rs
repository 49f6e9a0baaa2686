//! The serial link to the firmware in qemu: answers, instruction counts,
//! and recovery from every kind of damaged frame in both directions.
use std::time::{Duration, Instant};

use microvalue_cli::pil::faults::Fault;
use microvalue_cli::pil::link::{Link, LinkError, LinkSettings, Transport};
use microvalue_runtime::wire::{Request, Response, Status, Target};
use microvalue_tests::pil::faulty_reacher_link;

fn request(goal: [f32; 3]) -> Request<'static> {
    Request::new(
        0,
        9,
        &[0.1, -0.2, 0.3, 0.0, 0.0, 0.0],
        Target::goal(&goal).unwrap(),
    )
    .unwrap()
}

/// The action the reacher blob must choose for [`request`]: each axis
/// toward the goal when more than 2.5 cm away (index 9 x + 3 y + z).
fn expected_index(goal: [f32; 3]) -> u8 {
    let tcp = [0.1, -0.2, 0.3];
    let digit = |k: usize| {
        let d: f32 = goal[k] - tcp[k];
        if d > 0.025 {
            2
        } else if d < -0.025 {
            0
        } else {
            1
        }
    };
    9 * digit(0) + 3 * digit(1) + digit(2)
}

fn assert_reacher_answer(response: &Response, goal: [f32; 3]) {
    assert_eq!(response.status, Status::Ok, "{response:?}");
    assert_eq!(response.action_index, expected_index(goal), "{response:?}");
    // Two small dense layers: hundreds to a few thousand instructions.
    assert!(
        (200..20_000).contains(&response.instructions),
        "{response:?}"
    );
}

#[test]
fn the_firmware_answers_with_the_action_and_its_instruction_count() {
    let mut link = faulty_reacher_link();
    for goal in [[0.3, -0.2, 0.1], [0.1, 0.0, 0.31], [0.09, -0.5, 0.6]] {
        let response = link.exchange(&request(goal)).unwrap();
        assert_reacher_answer(&response, goal);
    }
    let bad = Request::new(0, 1, &[0.0; 4], Target::goal(&[0.0; 3]).unwrap()).unwrap();
    let response = link.exchange(&bad).unwrap();
    assert_eq!(response.status, Status::BadRequest);
    let task = Request::new(0, 1, &[0.0; 6], Target::Task("A&(")).unwrap();
    assert_eq!(link.exchange(&task).unwrap().status, Status::BadRequest);
}

#[test]
fn every_fault_in_either_direction_is_survived() {
    let mut link = faulty_reacher_link();
    let faults = [
        Fault::Corrupt,
        Fault::Truncate,
        Fault::Duplicate,
        Fault::Drop,
    ];
    let goal = [0.3, -0.2, 0.1];
    for (round, &fault) in faults.iter().enumerate() {
        for (to_device, from_device) in [(&[fault][..], &[][..]), (&[][..], &[fault][..])] {
            link.transport_mut().plan(to_device, from_device);
            let goal = [goal[0], goal[1] + 0.1 * round as f32, goal[2]];
            let response = link
                .exchange(&request(goal))
                .unwrap_or_else(|e| panic!("{fault:?}: {e}"));
            assert_reacher_answer(&response, goal);
        }
    }
    let stats = link.stats();
    assert_eq!(stats.exchanges, 8, "{stats:?}");
    // Lost or damaged requests and responses are sent again; a duplicated
    // response shows up as stale on the next exchange.
    assert!(stats.retries >= 4, "{stats:?}");
    assert!(stats.rejected_frames >= 2, "{stats:?}");
    assert!(stats.stale_responses >= 1, "{stats:?}");
    // Several faults in a row, still within the tries.
    link.transport_mut()
        .plan(&[Fault::Drop, Fault::Corrupt], &[Fault::Truncate]);
    assert_reacher_answer(&link.exchange(&request(goal)).unwrap(), goal);
}

/// A device that never answers.
struct Silent;

impl Transport for Silent {
    fn send(&mut self, _: &[u8]) -> Result<(), LinkError> {
        Ok(())
    }

    fn receive(&mut self, deadline: Instant) -> Result<Option<u8>, LinkError> {
        std::thread::sleep(deadline.saturating_duration_since(Instant::now()));
        Ok(None)
    }
}

#[test]
fn a_silent_device_times_out_instead_of_hanging() {
    let settings = LinkSettings {
        timeout: Duration::from_millis(50),
        tries: 3,
    };
    let started = Instant::now();
    let error = Link::new(Silent, settings)
        .exchange(&request([0.0; 3]))
        .unwrap_err();
    assert!(
        matches!(error, LinkError::NoResponse { tries: 3, .. }),
        "{error}"
    );
    assert!(started.elapsed() < Duration::from_secs(2));
}

#[test]
fn every_fault_on_every_try_gives_up_with_an_error() {
    let mut link = faulty_reacher_link();
    link.transport_mut().plan(&[Fault::Drop; 4], &[]);
    let error = link.exchange(&request([0.0; 3])).unwrap_err();
    assert!(matches!(error, LinkError::NoResponse { .. }), "{error}");
    // The link recovers for the next request.
    let goal = [0.3, -0.2, 0.1];
    assert_reacher_answer(&link.exchange(&request(goal)).unwrap(), goal);
}
