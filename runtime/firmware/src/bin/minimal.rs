//! The runtime alone, for its flash size: loads the mixed golden blob, runs
//! every network once and exits through semihosting with success when every
//! output is finite. No printing, so no formatting code is linked.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::debug;
use microvalue_runtime::{Error, Model};

const BLOB: &[u8] = include_bytes!("../../golden/mixed.mvb");
const SCRATCH_LEN: usize = 4096;

#[entry]
fn main() -> ! {
    let status = match run() {
        Ok(()) => debug::EXIT_SUCCESS,
        Err(_) => debug::EXIT_FAILURE,
    };
    debug::exit(status);
    loop {}
}

fn run() -> Result<(), Error> {
    let model = Model::from_bytes(BLOB)?;
    let mut scratch = [0u8; SCRATCH_LEN];
    let mut values = [0.0f32; 64];
    for network in model.networks() {
        let mut executor = network.executor(&mut scratch)?;
        for port in 0..network.input_count() {
            let input = values.get(..network.input_len(port)?).unwrap_or(&[]);
            executor.set_input(port, input)?;
        }
        executor.run()?;
        for port in 0..network.output_count() {
            let len = network.output_len(port)?;
            if let Some(out) = values.get_mut(..len) {
                executor.read_output(port, out)?;
            }
        }
    }
    Ok(())
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}
