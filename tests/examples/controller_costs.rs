//! Instructions per control step of the serial firmware running the
//! default regions4 controllers, for
//! `runtime/firmware/measure-controllers.sh`. The blobs have the real
//! shapes and random weights (the counts depend on shapes, not values):
//!
//! * `blobs DIR`: writes `DIR/<name>.mvb` and prints one line per blob,
//!   `<name> <blob bytes> <scratch bytes> <task>...`: the WVF (regions4
//!   heads, 12 -> 64 -> 64 -> 6 x 27, BCQ behaviour 6 -> 32 -> 27) with the
//!   trainer's default 4 goals (one per region) and with 8, in f32, w8 and
//!   w8a8, the DVF device configuration (hidden 24, one block, N = K = 2,
//!   one behaviour goal) in f32, w8 and w8a8, and, in f32, the trade-off
//!   around it (three behaviour goals; N, K in {1, 2, 4}; widths 16 and
//!   32), with the tasks to measure;
//! * `steps ELF BLOB TASK EPISODES`: plays regions4 episodes (layout seed
//!   0) on the serial firmware `ELF` serving `BLOB` in qemu and prints
//!   `steps mean max` of the instructions each step took.
use microvalue_cli::pil::firmware::start_serial;
use microvalue_cli::pil::link::{Link, LinkSettings, Transport};
use microvalue_cli::pil::policy::{evaluate_in_turn, PilPolicy};
use microvalue_model::dvf::networks::DenoiserShape;
use microvalue_runtime::wire::Server;
use microvalue_runtime::Model;
use microvalue_sim::env::EnvConfig;
use microvalue_sim::policy::TaskSpec;
use microvalue_sim::scenario::Scenario;
use microvalue_tests::controller_blobs::{dvf_blob, random_dvf, DvfActing, Mode, WvfTwin};
use microvalue_trainer::dvf::device::DEVICE;

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.as_slice() {
        [command, dir] if command == "blobs" => blobs(dir),
        [command, elf, blob, task, episodes] if command == "steps" => {
            steps(elf, blob, task, episodes.parse()?)
        }
        _ => Err("usage: controller_costs blobs DIR | steps ELF BLOB TASK EPISODES".into()),
    }
}

fn blobs(dir: &str) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    let wvf8 = WvfTwin::regions(7, &[64, 64], Some(0.3));
    // The first four goals of the twin are the region centres: the trainer's default goal set.
    let mut wvf4 = wvf8.clone();
    wvf4.goals.truncate(4);
    let device = DvfActing {
        steps: DEVICE.sampling_steps,
        samples: DEVICE.samples as u8,
        behaviour_goals: DEVICE.behaviour_goals as u8,
        explore: 0.0,
    };
    let mut written: Vec<(String, Vec<u8>, &str)> = Vec::new();
    for (goals, wvf) in [(4, &wvf4), (8, &wvf8)] {
        for mode in Mode::ALL {
            let name = format!("wvf64g{goals}-{}", mode.name());
            written.push((name, wvf.blob(mode), "(A|B)&!C"));
        }
    }
    let dvf24 = random_dvf(7, DEVICE.shape, 16);
    for mode in Mode::ALL {
        let name = format!("dvf24-{}", mode.name());
        written.push((name, dvf_blob(&dvf24, device, mode), "A !A"));
    }
    // The trade-off around the device configuration, in f32: every behaviour goal of a
    // three-region task, other sample and step counts, other widths.
    let all_goals = DvfActing {
        behaviour_goals: 3,
        ..device
    };
    written.push((
        "dvf24g3-f32".into(),
        dvf_blob(&dvf24, all_goals, Mode::F32),
        "!A",
    ));
    for (samples, steps) in [(1, 2), (2, 1), (4, 2), (2, 4)] {
        let acting = DvfActing {
            samples,
            steps,
            ..device
        };
        let name = format!("dvf24n{samples}k{steps}-f32");
        written.push((name, dvf_blob(&dvf24, acting, Mode::F32), "!A"));
    }
    for hidden in [16, 32] {
        let shape = DenoiserShape {
            hidden,
            ..DEVICE.shape
        };
        let name = format!("dvf{hidden}-f32");
        let blob = dvf_blob(&random_dvf(7, shape, 16), device, Mode::F32);
        written.push((name, blob, "!A"));
    }
    for (name, blob, tasks) in written {
        let model = Model::from_bytes(&blob)?;
        let scratch = Server::required_scratch(&model)?;
        std::fs::write(format!("{dir}/{name}.mvb"), &blob)?;
        println!("{name} {} {scratch} {tasks}", blob.len());
    }
    Ok(())
}

fn steps(elf: &str, blob: &str, task: &str, episodes: u64) -> Result<()> {
    let scenario = Scenario::regions4(0);
    let spec = TaskSpec::Regions {
        regions: scenario.region_list().to_vec(),
        task: Box::new(task.parse()?),
    };
    let transport = start_serial(elf.as_ref(), blob.as_ref())?;
    let link: Link<Box<dyn Transport + Send>> =
        Link::new(Box::new(transport), LinkSettings::default());
    let mut pil = PilPolicy::new(link, microvalue_runtime::control::DvfReward::Dense);
    let config = EnvConfig::default();
    evaluate_in_turn(&mut pil, &config, &scenario, &spec, episodes, 1);
    let record = pil.record();
    if let Some(error) = &record.error {
        return Err(format!("the firmware failed: {error}").into());
    }
    let counts = &record.instructions;
    let mean = counts.iter().map(|&n| n as f64).sum::<f64>() / counts.len().max(1) as f64;
    let max = counts.iter().max().copied().unwrap_or(0);
    println!("{} {mean:.0} {max}", counts.len());
    Ok(())
}
