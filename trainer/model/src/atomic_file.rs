//! Files written atomically: a reader, or a process started after a crash, sees the old
//! content or the new, never a torn file. Every file the project writes goes through [`write()`].
//!
//! A temporary is never left behind by a process that is told to stop: on Unix, SIGINT and
//! SIGTERM (where nothing else handles them) first remove the temporaries being written, then
//! end the process as the signal would have. A SIGKILL cannot be caught; its temporary is
//! removed by the next write of the same name.
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` through a temporary file beside it (`.NAME.tmp-PID`), synced, then
/// renamed over `path`; the rename itself is synced where the directory can be opened.
///
/// A failed write removes its temporary file. Temporaries that killed processes left beside
/// `path` (their process no longer runs) are removed first, so a crash leaves no garbage
/// beyond the next write of the same name.
pub fn write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    remove_orphans(path);
    let temp = temporary(path, std::process::id());
    #[cfg(unix)]
    let _removed_on_signal = on_signal::Registration::new(&temp);
    let result = (|| {
        let mut file = fs::File::create(&temp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        drop(file);
        fs::rename(&temp, path)
    })();
    if result.is_err() {
        // Best effort: the temporary file is garbage after a failed write.
        let _ = fs::remove_file(&temp);
        return result;
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        // Persist the rename; a directory that cannot be opened for sync is not an error on
        // platforms without directory handles.
        if let Ok(dir) = fs::File::open(parent) {
            let _ = dir.sync_all();
        }
    }
    Ok(())
}

/// Removal of the temporaries being written when SIGINT or SIGTERM ends the process.
#[cfg(unix)]
mod on_signal {
    use std::ffi::{c_char, c_int, CString};
    use std::path::Path;
    use std::ptr::null_mut;
    use std::sync::atomic::{AtomicPtr, Ordering};
    use std::sync::Once;

    /// Temporaries being written, as C strings the handler can unlink without allocating.
    /// More concurrent writes than slots go unregistered: the next write of their name
    /// removes what a signal leaves of them.
    static SLOTS: [AtomicPtr<c_char>; 16] = [const { AtomicPtr::new(null_mut()) }; 16];
    static INSTALL: Once = Once::new();
    const SIGNALS: [c_int; 2] = [libc::SIGINT, libc::SIGTERM];

    /// A temporary registered for removal on a signal until this is dropped.
    pub(super) struct Registration {
        slot: Option<&'static AtomicPtr<c_char>>,
    }

    impl Registration {
        pub(super) fn new(temp: &Path) -> Self {
            INSTALL.call_once(install);
            let Ok(path) = CString::new(temp.as_os_str().as_encoded_bytes()) else {
                return Registration { slot: None };
            };
            let raw = path.into_raw();
            for slot in &SLOTS {
                if slot
                    .compare_exchange(null_mut(), raw, Ordering::AcqRel, Ordering::Acquire)
                    .is_ok()
                {
                    return Registration { slot: Some(slot) };
                }
            }
            // SAFETY: `raw` came from `into_raw` above and was not stored anywhere.
            drop(unsafe { CString::from_raw(raw) });
            Registration { slot: None }
        }
    }

    impl Drop for Registration {
        fn drop(&mut self) {
            let Some(slot) = self.slot else { return };
            let raw = slot.swap(null_mut(), Ordering::AcqRel);
            if !raw.is_null() {
                // SAFETY: only `Registration::new` stores pointers, from `into_raw`, and the
                // swap gives each to exactly one owner (this drop or the handler, which exits).
                drop(unsafe { CString::from_raw(raw) });
            }
        }
    }

    /// Installs the handler for each signal that still has its default action, so that a
    /// program's own handling is left alone.
    fn install() {
        for signal in SIGNALS {
            // SAFETY: plain sigaction calls with zeroed, then filled, structs; the handler is
            // async-signal-safe (atomics, unlink, signal, raise).
            unsafe {
                let mut old: libc::sigaction = std::mem::zeroed();
                if libc::sigaction(signal, std::ptr::null(), &mut old) != 0
                    || old.sa_sigaction != libc::SIG_DFL
                {
                    continue;
                }
                let mut action: libc::sigaction = std::mem::zeroed();
                action.sa_sigaction = handler as extern "C" fn(c_int) as libc::sighandler_t;
                libc::sigemptyset(&mut action.sa_mask);
                libc::sigaction(signal, &action, std::ptr::null_mut());
            }
        }
    }

    extern "C" fn handler(signal: c_int) {
        for slot in &SLOTS {
            let raw = slot.swap(null_mut(), Ordering::AcqRel);
            if !raw.is_null() {
                // SAFETY: `raw` is a NUL-terminated path from `CString::into_raw`; unlink is
                // async-signal-safe. The string is not freed: the process ends below.
                unsafe { libc::unlink(raw) };
            }
        }
        // SAFETY: restoring the default action and raising the signal again ends the process
        // as the signal would have; both are async-signal-safe.
        unsafe {
            libc::signal(signal, libc::SIG_DFL);
            libc::raise(signal);
        }
    }
}

/// The temporary file process `pid` writes `path` through.
fn temporary(path: &Path, pid: u32) -> PathBuf {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    path.with_file_name(format!(".{name}.tmp-{pid}"))
}

/// Removes the temporaries of `path` whose writer no longer runs. Only Linux says cheaply
/// whether a process runs (`/proc/PID`); elsewhere nothing is removed.
fn remove_orphans(path: &Path) {
    if !cfg!(target_os = "linux") {
        return;
    }
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let prefix = format!(".{name}.tmp-");
    let parent = match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(parent) => parent,
        None => Path::new("."),
    };
    let Ok(entries) = fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(pid) = file_name
            .to_str()
            .and_then(|n| n.strip_prefix(&prefix))
            .and_then(|pid| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = fs::remove_file(entry.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("microvalue-atomic-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = dir("replace");
        let path = dir.join("a.bin");
        write(&path, b"old").unwrap();
        write(&path, b"new").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new");
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 1);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_dead_writers_temporary_is_removed_and_a_live_ones_kept() {
        let dir = dir("orphans");
        let path = dir.join("data.mvd");
        // Far above any pid_max: no such process runs.
        let dead = temporary(&path, 4_000_000_000);
        // PID 1 always runs.
        let live = temporary(&path, 1);
        let other = dir.join(".other.mvd.tmp-4000000000");
        for file in [&dead, &live, &other] {
            fs::write(file, b"partial").unwrap();
        }
        write(&path, b"whole").unwrap();
        assert_eq!(!dead.exists(), cfg!(target_os = "linux"));
        assert!(live.exists(), "a running writer's temporary is its own");
        assert!(
            other.exists(),
            "temporaries of other names are not this write's"
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    /// Run by [`sigterm_during_a_write_removes_its_temporary`] in a child process: registers a
    /// temporary as `write` does, then receives SIGTERM.
    #[test]
    #[cfg(unix)]
    fn signalled_writer() {
        let Some(temp) = std::env::var_os("MICROVALUE_SIGNALLED_TEMP") else {
            return;
        };
        let temp = PathBuf::from(temp);
        fs::write(&temp, b"partial").unwrap();
        let _registration = on_signal::Registration::new(&temp);
        // SAFETY: raising a signal in the current process.
        unsafe { libc::raise(libc::SIGTERM) };
        unreachable!("SIGTERM ends the process");
    }

    #[test]
    #[cfg(unix)]
    fn sigterm_during_a_write_removes_its_temporary() {
        use std::os::unix::process::ExitStatusExt as _;
        let dir = dir("signal");
        let temp = temporary(&dir.join("data.mvd"), 12345);
        let status = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "atomic_file::tests::signalled_writer",
                "--test-threads",
                "1",
            ])
            .env("MICROVALUE_SIGNALLED_TEMP", &temp)
            .stdout(std::process::Stdio::null())
            .status()
            .unwrap();
        assert_eq!(status.signal(), Some(libc::SIGTERM), "{status}");
        assert!(!temp.exists(), "the temporary outlived the signal");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let dir = dir("fail");
        let path = dir.join("sub");
        fs::create_dir(&path).unwrap();
        fs::write(path.join("keep"), b"x").unwrap();
        // Renaming a file over a non-empty directory fails.
        assert!(write(&path, b"bytes").is_err());
        assert!(path.join("keep").exists());
        assert!(!temporary(&path, std::process::id()).exists());
        fs::remove_dir_all(&dir).unwrap();
    }
}
