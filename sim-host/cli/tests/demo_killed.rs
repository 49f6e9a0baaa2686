//! A demo killed with SIGKILL takes the step it was running with it: no subprocess outlives
//! the demo to hold its locks or its CPU.
#![cfg(target_os = "linux")]
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The processes whose parent is `parent`, from `/proc/PID/stat` (field 4).
fn children_of(parent: u32) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|entry| entry.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&pid| {
            std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
                let after_name = stat.rsplit(')').next().unwrap_or_default();
                after_name.split_whitespace().nth(1) == Some(&parent.to_string())
            })
        })
        .collect()
}

/// Whether `pid` runs (a zombie, state `Z`, does not).
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        let after_name = stat.rsplit(')').next().unwrap_or_default();
        after_name.split_whitespace().next() != Some("Z")
    })
}

#[test]
fn a_killed_demo_leaves_no_step_running() {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("demo-killed");
    let _ = std::fs::remove_dir_all(&out);
    let mut demo = Command::new(env!("CARGO_BIN_EXE_microvalue"))
        .args(["demo", "--quick", "--out"])
        .arg(&out)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    // A step is a `microvalue` subprocess (the toolchain checks before it are short-lived).
    // Between fork and exec a child still shows the demo's own command line, and it has not
    // yet asked for its parent-death signal: stopping it then would keep it alive for good,
    // so only a child that has exec'd (a command line other than the demo's) counts.
    let demo_cmdline = std::fs::read(format!("/proc/{}/cmdline", demo.id())).unwrap();
    let is_step = |pid: &u32| {
        std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|cmdline| {
            cmdline != demo_cmdline
                && cmdline.split(|&b| b == 0).next()
                    == Some(env!("CARGO_BIN_EXE_microvalue").as_bytes())
        })
    };
    let steps = loop {
        let steps: Vec<u32> = children_of(demo.id()).into_iter().filter(is_step).collect();
        if !steps.is_empty() {
            break steps;
        }
        assert!(
            demo.try_wait().unwrap().is_none(),
            "the demo ended before its first step"
        );
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no step started in 2 minutes"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    // Stopped, a step cannot finish on its own before the check below; SIGKILL still ends it.
    for &pid in &steps {
        // SAFETY: sending a signal to a process this test's demo started.
        unsafe { libc::kill(pid as libc::pid_t, libc::SIGSTOP) };
    }
    demo.kill().unwrap(); // SIGKILL: the demo cannot clean up after itself
    demo.wait().unwrap();
    let killed = Instant::now();
    while steps.iter().any(|&pid| alive(pid)) && killed.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let running: Vec<u32> = steps.iter().copied().filter(|&pid| alive(pid)).collect();
    for &pid in &running {
        // SAFETY: as above; a failing run does not leave its steps behind either.
        unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
    }
    assert!(
        running.is_empty(),
        "steps {running:?} outlived the killed demo"
    );
    let _ = std::fs::remove_dir_all(&out);
}
