//! The blob's controller as a `Controller` of the evaluator, on the device
//! ([`PilController`]: the serial firmware in qemu) or in process
//! ([`InProcessController`]: the same `wire::Server` on the host). For the
//! same blob, observations, task and seeds both choose the same actions.
use std::sync::{Arc, Mutex};

use microvalue_runtime::wire::{
    decode_response, encode_request, Request, Response, Server, Status, Target, MAX_FRAME,
};
use microvalue_runtime::Model;

use super::link::{Link, Transport};
use crate::controller::{Controller, TaskSpec};
use crate::env::{Action, Observation};

/// The seed of step `step` of the episode seeded with `episode`
/// (SplitMix64 of their combination), sent with each request.
pub fn step_seed(episode: u64, step: u64) -> u64 {
    let mut z = episode ^ step.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// What a controller sends for `obs` under `task` (sequence 0: the link
/// numbers requests).
fn request<'t>(obs: &Observation, task: &'t TaskSpec, text: &'t str, seed: u64) -> Request<'t> {
    let target = match task {
        TaskSpec::Reach => Target::Goal(obs.desired_goal),
        TaskSpec::Regions { .. } => Target::Task(text),
    };
    Request::new(0, seed, &obs.observation, target).expect("6 values fit the wire's 16")
}

/// The task's text as the wire carries it.
fn task_text(task: &TaskSpec) -> String {
    match task {
        TaskSpec::Reach => String::new(),
        TaskSpec::Regions { task, .. } => task.to_string(),
    }
}

/// Episode seed and step counter, shared by both controllers.
#[derive(Debug, Clone, Copy, Default)]
struct Steps {
    episode_seed: u64,
    step: u64,
}

impl Steps {
    fn starting(episode_seed: u64) -> Self {
        Steps {
            episode_seed,
            step: 0,
        }
    }

    fn next_seed(&mut self) -> u64 {
        let seed = step_seed(self.episode_seed, self.step);
        self.step += 1;
        seed
    }
}

/// What the device reported over an evaluation.
#[derive(Debug, Default)]
pub struct PilRecord {
    /// Instructions of every answered step, in the order answered.
    pub instructions: Vec<u32>,
    /// The first failure (link or device); later steps act with zeros.
    pub error: Option<String>,
}

/// The firmware in qemu as a controller. Clones share one link (one qemu),
/// so parallel episodes take turns on it; each step is a pure function of
/// its request, so the order of turns does not change any action.
#[derive(Clone)]
pub struct PilController {
    link: Arc<Mutex<Link<Box<dyn Transport + Send>>>>,
    record: Arc<Mutex<PilRecord>>,
    steps: Steps,
}

impl PilController {
    /// A controller over `link`.
    pub fn new(link: Link<Box<dyn Transport + Send>>) -> Self {
        PilController {
            link: Arc::new(Mutex::new(link)),
            record: Arc::default(),
            steps: Steps::default(),
        }
    }

    /// The instructions per step and the first failure so far.
    pub fn record(&self) -> std::sync::MutexGuard<'_, PilRecord> {
        self.record.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The link's recovery counts.
    pub fn link_stats(&self) -> super::link::LinkStats {
        self.link.lock().unwrap_or_else(|e| e.into_inner()).stats()
    }

    /// The device's full response for `obs` under `task` with `seed`.
    pub fn respond(
        &self,
        obs: &Observation,
        task: &TaskSpec,
        seed: u64,
    ) -> Result<Response, String> {
        let text = task_text(task);
        let mut link = self.link.lock().unwrap_or_else(|e| e.into_inner());
        link.exchange(&request(obs, task, &text, seed))
            .map_err(|e| e.to_string())
    }
}

impl Controller for PilController {
    fn reset(&mut self, seed: u64) {
        self.steps = Steps::starting(seed);
    }

    fn act(&mut self, obs: &Observation, task: &TaskSpec) -> Action {
        let seed = self.steps.next_seed();
        if self.record().error.is_some() {
            return [0.0; 3];
        }
        let outcome = self.respond(obs, task, seed).and_then(checked);
        let mut record = self.record();
        match outcome {
            Ok(response) => {
                record.instructions.push(response.instructions);
                response.action
            }
            Err(error) => {
                record.error.get_or_insert(error);
                [0.0; 3]
            }
        }
    }
}

/// The response if the step ran, else why not.
fn checked(response: Response) -> Result<Response, String> {
    match response.status {
        Status::Ok => Ok(response),
        status => Err(format!(
            "the device answered {status:?} (detail {}; runtime/src/WIRE.md)",
            response.detail
        )),
    }
}

/// The same protocol server as the firmware's, run on the host.
#[derive(Clone)]
pub struct InProcessController {
    blob: Arc<Vec<u8>>,
    steps: Steps,
}

impl InProcessController {
    /// A controller for `blob`; fails if the blob does not load.
    pub fn new(blob: Vec<u8>) -> Result<Self, microvalue_runtime::Error> {
        Model::from_bytes(&blob)?;
        Ok(InProcessController {
            blob: Arc::new(blob),
            steps: Steps::default(),
        })
    }

    /// The full response for `obs` under `task` with `seed`, through the
    /// request and response frames.
    pub fn respond(&self, obs: &Observation, task: &TaskSpec, seed: u64) -> Response {
        let text = task_text(task);
        // The blob loaded in `new`, and frames of a valid request fit.
        let failure = Response::failure(0, Status::Runtime, 0);
        let Ok(model) = Model::from_bytes(&self.blob) else {
            return failure;
        };
        let mut scratch = vec![0u8; model.scratch_len()];
        let mut server = Server::new(&model, &mut scratch);
        let mut frame = [0u8; MAX_FRAME];
        let mut answer = [0u8; MAX_FRAME];
        let exchanged = encode_request(&request(obs, task, &text, seed), &mut frame)
            .and_then(|len| server.answer(&mut frame[..len - 1], &mut answer, |step| (step(), 0)))
            .and_then(|len| decode_response(&mut answer[..len - 1]));
        exchanged.unwrap_or(failure)
    }
}

impl Controller for InProcessController {
    fn reset(&mut self, seed: u64) {
        self.steps = Steps::starting(seed);
    }

    fn act(&mut self, obs: &Observation, task: &TaskSpec) -> Action {
        let seed = self.steps.next_seed();
        self.respond(obs, task, seed).action
    }
}
