//! Child processes that die with the process that started them.
//!
//! `demo` runs every step as a `microvalue` subprocess, and `eval --pil` runs cargo and qemu:
//! killing the parent, even with SIGKILL, must not leave them running (holding cargo's build
//! lock, a restarted demo would wait on them). On Linux each child asks the kernel for SIGKILL
//! when its parent dies (`PR_SET_PDEATHSIG`); a `microvalue` child does the same for its own
//! children, so the whole tree goes.
use std::process::Command;

/// Makes the process `command` starts receive SIGKILL when the calling thread's process dies.
///
/// The kernel sends the signal when the thread that spawned the child exits, so spawn from a
/// thread that lives as long as the child should: every caller spawns from the thread that runs
/// the command (the main thread of the binary; the calling thread of `microvalue.cli`).
pub fn dies_with_parent(command: &mut Command) -> &mut Command {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt as _;
        let parent = std::process::id();
        // SAFETY: the closure runs in the forked child before exec and calls only prctl and
        // getppid, both async-signal-safe; it allocates nothing and takes no lock.
        unsafe {
            command.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The parent may have died before the prctl: then nobody would send it.
                if libc::getppid() as u32 != parent {
                    return Err(std::io::Error::other("the parent process exited"));
                }
                Ok(())
            });
        }
    }
    command
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    fn alive(pid: u32) -> bool {
        // A zombie still has /proc/PID; its state letter is Z.
        std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
            stat.rsplit(')')
                .next()
                .is_some_and(|rest| !rest.trim_start().starts_with('Z'))
        })
    }

    #[test]
    fn a_child_dies_when_the_thread_that_started_it_ends() {
        // The kernel signals on the spawning thread's exit; a thread that ends stands in for
        // a parent that is killed, without killing the test.
        let mut sleep = Command::new("sleep");
        sleep.arg("300");
        let pid = std::thread::scope(|scope| {
            scope
                .spawn(|| dies_with_parent(&mut sleep).spawn().unwrap().id())
                .join()
                .unwrap()
        });
        let start = Instant::now();
        while alive(pid) && start.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(!alive(pid), "the child outlived the thread that started it");
    }
}
