//! The microvalue runtime on qemu's `mps2-an386` (Cortex-M4F).
//!
//! Loads the golden blobs embedded below, runs every network on its golden
//! inputs and prints each output's raw bytes in hex over semihosting (no
//! float formatting, so the host compares bits). Then it counts the
//! instructions of each benchmark network's dense layer with
//! SysTick (under `qemu -icount shift=0`, one tick is 40 instructions) and
//! reports the peak stack. Exits with status 0, or 1 on any error or panic.
//!
//! Output lines (the host test in `tests/tests/firmware_qemu.rs` parses them):
//! * `output <blob> <network> <case> <port> <hex>`
//! * `ticks <network> run <n>`: SysTick ticks of one whole run (case 0)
//! * `ticks <network> last-op before <b> with <w> macs <k> shape <in>x<out>`:
//!   the ticks of the ops before the last (`b`) and of all ops (`w`); the
//!   last op's own cost, its decoding included, is `w - b`
//! * `stack <blob> load <bytes> run <bytes>`: stack of `Model::from_bytes`
//!   and the deepest `Executor::run` of the blob's networks
//!
//! Both runs of a `last-op` line are bracketed by calls to `mix_start` and
//! `mix_end`, markers for `instruction-mix.py` (qemu's execution log); they
//! print nothing.
//! * `memory model <bytes> scratch <bytes>`
//! * `done`
#![no_std]
#![no_main]

use core::fmt::Write;

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use heapless::String;
use microvalue_firmware::{stack, Ticks};
use microvalue_runtime::{Error, Executor, Model};

/// Why a check failed.
enum Failure {
    /// The runtime reported an error.
    Runtime(Error),
    /// The golden inputs ran out before the cases did.
    InputsExhausted,
    /// The core peripherals or the scratch arena were taken twice.
    AlreadyTaken,
}

impl From<Error> for Failure {
    fn from(error: Error) -> Self {
        Failure::Runtime(error)
    }
}

impl core::fmt::Display for Failure {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Failure::Runtime(error) => write!(f, "{error}"),
            Failure::InputsExhausted => f.write_str("golden inputs shorter than the cases"),
            Failure::AlreadyTaken => f.write_str("peripherals or scratch taken twice"),
        }
    }
}

/// A golden blob, its inputs (f32, little-endian) and cases per network.
struct Golden {
    tag: &'static str,
    blob: &'static [u8],
    inputs: &'static [u8],
    cases: usize,
}

/// A bench blob of `golden/`: one dense layer per mode, `bench<in>x<out>`.
macro_rules! bench {
    ($tag:literal) => {
        Golden {
            tag: $tag,
            blob: include_bytes!(concat!("../golden/", $tag, ".mvb")),
            inputs: include_bytes!(concat!("../golden/", $tag, "-inputs.f32")),
            cases: 1,
        }
    };
}

const GOLDEN: [Golden; 4] = [
    Golden {
        tag: "mixed",
        blob: include_bytes!("../golden/mixed.mvb"),
        inputs: include_bytes!("../golden/mixed-inputs.f32"),
        cases: 4,
    },
    bench!("bench128x128"),
    bench!("bench48x48"),
    bench!("bench12x64"),
];

/// Scratch arena for every network of the golden blobs.
const SCRATCH_LEN: usize = 4096;
/// Longest network input.
const MAX_INPUT: usize = 128;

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

fn run() -> Result<(), Failure> {
    if cfg!(feature = "deliberate-panic") {
        panic!("deliberate panic (feature deliberate-panic)");
    }
    let peripherals = cortex_m::Peripherals::take().ok_or(Failure::AlreadyTaken)?;
    let ticks = Ticks::start(peripherals.SYST);
    let scratch = cortex_m::singleton!(: [u8; SCRATCH_LEN] = [0; SCRATCH_LEN])
        .ok_or(Failure::AlreadyTaken)?;
    for golden in &GOLDEN {
        check(golden, scratch, &ticks)?;
    }
    hprintln!(
        "memory model {} scratch {}",
        core::mem::size_of::<Model<'static>>(),
        SCRATCH_LEN
    );
    hprintln!("done");
    Ok(())
}

/// Runs every network of `golden` on its cases and prints the outputs.
fn check(golden: &Golden, scratch: &mut [u8], ticks: &Ticks) -> Result<(), Failure> {
    let (model, load_stack) = stack::measure(|| Model::from_bytes(golden.blob));
    let model = model?;
    let mut run_stack = 0;
    let mut inputs = golden
        .inputs
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]));
    for network in model.networks() {
        let mut executor = network.executor(scratch)?;
        for case in 0..golden.cases {
            for port in 0..network.input_count() {
                let mut values = [0.0f32; MAX_INPUT];
                let values = &mut values[..network.input_len(port)?];
                for value in values.iter_mut() {
                    *value = inputs.next().ok_or(Failure::InputsExhausted)?;
                }
                executor.set_input(port, values)?;
            }
            if case == 0 {
                let ((result, run_ticks), used) = stack::measure(|| ticks.count(|| executor.run()));
                result?;
                run_stack = run_stack.max(used);
                hprintln!("ticks {} run {}", network.name(), run_ticks);
            } else {
                executor.run()?;
            }
            print_outputs(golden.tag, case, &executor)?;
        }
        if network.name().starts_with("bench-") {
            count_last_op(&mut executor, ticks)?;
        }
    }
    hprintln!("stack {} load {} run {}", golden.tag, load_stack, run_stack);
    Ok(())
}

fn print_outputs(tag: &str, case: usize, executor: &Executor<'_, '_, '_>) -> Result<(), Error> {
    let network = executor.network();
    for port in 0..network.output_count() {
        let mut line: String<1200> = String::new();
        for byte in executor.output_bytes(port)? {
            // The line holds the longest output (128 f32); a full line shows as a mismatch.
            let _ = write!(line, "{byte:02x}");
        }
        hprintln!(
            "output {} {} {} {} {}",
            tag,
            network.name(),
            case,
            port,
            line
        );
    }
    Ok(())
}

/// Counts the ticks of the network's ops before the last, then of all its
/// ops: the difference is the last op's cost in a whole run. Running one op
/// alone would not do, as reaching it decodes the ops before it.
fn count_last_op(executor: &mut Executor<'_, '_, '_>, ticks: &Ticks) -> Result<(), Error> {
    let network = executor.network();
    let last = network
        .op_count()
        .checked_sub(1)
        .ok_or(Error::NoSuchOps { end: 1, count: 0 })?;
    let mut bracketed = |ops| {
        mix_start();
        let (result, op_ticks) = ticks.count(|| executor.run_ops(ops));
        mix_end();
        result.map(|()| op_ticks)
    };
    let before = bracketed(0..last)?;
    let with = bracketed(0..last + 1)?;
    let (n_in, n_out) = (network.input_len(0)?, network.output_len(0)?);
    hprintln!(
        "ticks {} last-op before {} with {} macs {} shape {}x{}",
        network.name(),
        before,
        with,
        n_in * n_out,
        n_in,
        n_out
    );
    Ok(())
}

/// Marks the start of a measured run for `instruction-mix.py`, which finds
/// this function's address in the symbol table and counts the instructions
/// qemu executes from its return to the call of [`mix_end`]. Outside
/// `ticks.count`, so SysTick does not see it. Distinct bodies keep the two
/// from being merged into one address.
#[inline(never)]
#[no_mangle]
extern "C" fn mix_start() {
    core::hint::black_box(0x4d49_5853_u32); // "MIXS"
}

/// Marks the end of a measured run (see [`mix_start`]).
#[inline(never)]
#[no_mangle]
extern "C" fn mix_end() {
    core::hint::black_box(0x4d49_5845_u32); // "MIXE"
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}
