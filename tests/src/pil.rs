//! Processor-in-the-loop fixtures: a hand-built reacher WVF blob, the
//! serial firmware (built once per test binary; every blob runs on it), qemu
//! running it with a blob in its flash region, and links to it.
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

use microvalue_cli::pil::faults::FaultyTransport;
use microvalue_cli::pil::firmware::{build_serial_firmware, firmware_dir, start_serial};
use microvalue_cli::pil::link::{Link, LinkSettings, QemuTransport};
use microvalue_export::blob::{
    default_action_table, BlobBuilder, BlobMetadata, ControllerSpec, NetworkBuilder, WvfSpec,
};
use microvalue_runtime::format::{Activation, Head};

/// A reacher as a WVF with one `Reach` head: a two-layer network over the
/// WVF input `[observation (6), goal (3), goal - tcp (3)]`, whose hidden
/// layer is `relu(goal - tcp)` and `relu(tcp - goal)`, and
/// `q_a = 20 a . (goal - tcp) - 0.5 |a|^2`, so the arg-max moves each axis
/// toward the goal while it is more than 2.5 cm away.
pub fn reacher_blob() -> Vec<u8> {
    let mut net = NetworkBuilder::new("reacher");
    let (x, h, q) = (
        net.f32_buffer(12).unwrap(),
        net.f32_buffer(6).unwrap(),
        net.f32_buffer(27).unwrap(),
    );
    net.input(x, None).output(q);
    let mut first = vec![0.0f32; 6 * 12];
    for k in 0..3 {
        first[k * 12 + 9 + k] = 1.0;
        first[(k + 3) * 12 + 9 + k] = -1.0;
    }
    net.dense_f32(x, h, &first, &[0.0; 6]).unwrap();
    net.activation(h, Activation::Relu).unwrap();
    let table = default_action_table();
    let mut second = Vec::new();
    let mut bias = Vec::new();
    for a in table.chunks(3) {
        second.extend(a.iter().map(|&c| 20.0 * c));
        second.extend(a.iter().map(|&c| -20.0 * c));
        bias.push(-0.5 * a.iter().map(|c| c * c).sum::<f32>());
    }
    net.dense_f32(h, q, &second, &bias).unwrap();
    BlobBuilder::new(BlobMetadata {
        gamma: 0.95,
        observation_dim: 6,
        action_dim: 3,
        goal_dim: 3,
        goal_in_observation: vec![0, 1, 2],
        success_distance: 0.05,
        producer: "microvalue-tests pil reacher".to_owned(),
        dataset_digest: [0; 32],
    })
    .network(net)
    .controller(ControllerSpec::Wvf(WvfSpec {
        q: "reacher".to_owned(),
        heads: vec![Head::Reach],
        behaviour: None,
    }))
    .build()
    .unwrap()
}

/// The serial firmware, built once.
pub fn serial_firmware() -> &'static PathBuf {
    static ELF: OnceLock<PathBuf> = OnceLock::new();
    ELF.get_or_init(|| build_serial_firmware().expect("the serial firmware builds"))
}

/// `blob` written as `runtime/firmware/target/pil-{name}.mvb`, for qemu's
/// loader; atomically, since test binaries running at once write the same
/// names while their qemus read them.
pub fn blob_file(name: &str, blob: &[u8]) -> PathBuf {
    let path = firmware_dir().join(format!("target/pil-{name}.mvb"));
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    microvalue_model::atomic_file::write(&path, blob).unwrap();
    path
}

/// [`reacher_blob`] as a file, written once.
pub fn reacher_blob_file() -> &'static PathBuf {
    static FILE: OnceLock<PathBuf> = OnceLock::new();
    FILE.get_or_init(|| blob_file("reacher", &reacher_blob()))
}

/// A fresh qemu running the serial firmware with the blob at `path`, ready.
pub fn serve(path: &Path) -> QemuTransport {
    start_serial(serial_firmware(), path).expect("the firmware serves the blob")
}

/// Short timeouts, so that the fault tests stay fast: a stand-in step
/// answers in milliseconds.
pub fn test_settings() -> LinkSettings {
    LinkSettings {
        timeout: Duration::from_millis(1500),
        tries: 4,
    }
}

/// A link to a fresh qemu running the reacher firmware, through a fault
/// injector that starts with no faults planned.
pub fn faulty_reacher_link() -> Link<FaultyTransport<QemuTransport>> {
    let transport = serve(reacher_blob_file());
    Link::new(FaultyTransport::new(transport), test_settings())
}
