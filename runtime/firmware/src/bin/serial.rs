//! The serial controller (processor in the loop): reads request frames on
//! UART0, runs one control step of its blob's controller per request (its
//! WVF or DVF, per the blob's controller section, kept across the steps of
//! an episode) and answers with the action and the instructions the step
//! took (SysTick under `qemu -icount shift=0`). Protocol:
//! `runtime/src/WIRE.md`. The blob is not part of the build: the firmware
//! reads it from its flash region (`memory.x`, `microvalue_firmware::blob`)
//! and validates it at boot, so one build serves every blob.
//!
//! Once the blob has loaded the firmware sends a lone delimiter, which a
//! receiver skips as an empty frame and the host takes as "ready". On a
//! region that holds no loadable blob it prints why on the host's stderr
//! (semihosting; its stdout is UART0's) and exits with failure, as on a
//! panic. A blob whose controller needs more than [`SCRATCH_LEN`] bytes of
//! scratch (or has no controller) is answered with `Runtime` / `BadRequest`
//! on every request.
#![no_std]
#![no_main]
#![deny(unsafe_code)]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, heprintln};
use microvalue_firmware::uart::Uart;
use microvalue_firmware::{blob, Ticks, INSTRUCTIONS_PER_TICK};
use microvalue_runtime::wire::{
    encode_response, FrameReader, Response, Server, Status, DELIMITER, MAX_FRAME,
};
use microvalue_runtime::Model;

/// Scratch arena for the controller: the default regions4 blobs need about
/// 1.2 KiB (WVF width 64 with BCQ, DVF device shape; measure-controllers.sh
/// prints each blob's need), so this leaves room for much wider networks.
const SCRATCH_LEN: usize = 16 * 1024;

#[entry]
fn main() -> ! {
    serve();
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}

/// Answers requests until a start-up check fails.
fn serve() {
    let Some(peripherals) = cortex_m::Peripherals::take() else {
        return;
    };
    let ticks = Ticks::start(peripherals.SYST);
    let Some(scratch) = cortex_m::singleton!(: [u8; SCRATCH_LEN] = [0; SCRATCH_LEN]) else {
        return;
    };
    let model = match Model::from_bytes(blob::stored()) {
        Ok(model) => model,
        Err(error) => {
            heprintln!("blob region at {:#010x}: {}", blob::address(), error);
            return;
        }
    };
    let mut server = Server::new(&model, scratch);
    let mut uart = Uart::enable();
    uart.write_all(&[DELIMITER]);
    let mut reader = FrameReader::new();
    let mut out = [0u8; MAX_FRAME];
    let measure = |step: &mut dyn FnMut() -> Response| {
        let (response, step_ticks) = ticks.count(step);
        (response, step_ticks.saturating_mul(INSTRUCTIONS_PER_TICK))
    };
    loop {
        let byte = uart.read_byte();
        let encoded = match reader.push(byte) {
            None => continue,
            Some(Ok(frame)) => server.answer(frame, &mut out, measure),
            Some(Err(error)) => {
                let failure = Response::failure(0, Status::BadFrame, error.code());
                encode_response(&failure, &mut out)
            }
        };
        if let Some(frame) = encoded.ok().and_then(|len| out.get(..len)) {
            uart.write_all(frame);
        }
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}
