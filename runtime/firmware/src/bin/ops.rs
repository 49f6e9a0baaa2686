//! Counts instructions op by op: for every network of the blob in the
//! firmware's blob region (`memory.x`; `measure-costs.sh` loads each blob
//! there with qemu's generic loader, so one build serves them all), its
//! inputs set to a fixed ramp, the SysTick ticks (40 instructions each under
//! `qemu -icount shift=0`) of each op in a run (decoding it included: the
//! ops up to it less the ops before it, over `REPEAT` runs) and of the whole
//! run. `measure-costs.sh` and `measure-controllers.sh` turn the lines into
//! instructions.
//!
//! Output lines: `blob <bytes> scratch <bytes>`, `repeat <runs>`, then per
//! network `op <network> <index> <ticks of the runs>` and
//! `run <network> <ticks>` (one run), then `overhead <ticks>` (an empty
//! measurement, which the whole runs include) and `done`.
#![no_std]
#![no_main]
#![deny(unsafe_code)]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use microvalue_firmware::{blob, Ticks};
use microvalue_runtime::{Error, Model};

const SCRATCH_LEN: usize = 256 * 1024;
const MAX_INPUT: usize = 1024;
/// Runs per op count: a count resolves one tick (40 instructions), so an op's
/// difference of two counts over REPEAT runs resolves 80 / REPEAT per run.
const REPEAT: usize = 8;

#[entry]
fn main() -> ! {
    let status = match run() {
        Ok(()) => debug::EXIT_SUCCESS,
        Err(error) => {
            hprintln!("error {}", error);
            debug::EXIT_FAILURE
        }
    };
    debug::exit(status);
    loop {}
}

fn run() -> Result<(), Error> {
    let peripherals = cortex_m::Peripherals::take().ok_or(Error::NoSuchNetwork)?;
    let ticks = Ticks::start(peripherals.SYST);
    let scratch =
        cortex_m::singleton!(: [u8; SCRATCH_LEN] = [0; SCRATCH_LEN]).ok_or(Error::NoSuchNetwork)?;
    let stored = blob::stored();
    let model = Model::from_bytes(stored)?;
    hprintln!("blob {} scratch {}", stored.len(), model.scratch_len());
    hprintln!("repeat {}", REPEAT);
    let ramp: [f32; MAX_INPUT] = core::array::from_fn(|i| ((i % 17) as f32 - 8.0) / 16.0);
    for network in model.networks() {
        let mut executor = network.executor(scratch)?;
        for port in 0..network.input_count() {
            let len = network.input_len(port)?;
            executor.set_input(port, ramp.get(..len).unwrap_or_default())?;
        }
        // Reaching an op decodes the ops before it, so an op's cost is the run up to and
        // including it less the run up to it, each run REPEAT times for resolution.
        let mut prefix = |end: usize| -> Result<u32, Error> {
            let (result, runs) =
                ticks.count(|| (0..REPEAT).try_for_each(|_| executor.run_ops(0..end)));
            result.map(|()| runs)
        };
        let mut before = prefix(0)?;
        for op in 0..network.op_count() {
            let with = prefix(op + 1)?;
            hprintln!("op {} {} {}", network.name(), op, with.wrapping_sub(before));
            before = with;
        }
        let (result, run_ticks) = ticks.count(|| executor.run());
        result?;
        hprintln!("run {} {}", network.name(), run_ticks);
    }
    let ((), overhead) = ticks.count(|| ());
    hprintln!("overhead {}", overhead);
    hprintln!("done");
    Ok(())
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}
