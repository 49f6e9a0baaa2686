//! The blob's controller as a `Policy` of the evaluator, on the device
//! ([`PilPolicy`]: the serial firmware in qemu) or in process
//! ([`InProcessPolicy`]: the same `wire::Server` on a thread of the
//! host, fed the same frames). Both run the blob's real WVF or DVF
//! controller, which keeps state across the steps of an episode (a DVF's
//! observation history), so episodes play one after another
//! ([`evaluate_in_turn`]). For the same blob, observations, task and seeds
//! both choose the same actions, and the same as `model_controller`'s.
use std::sync::mpsc;

use microvalue_runtime::control::DvfReward;
use microvalue_runtime::wire::{
    decode_response, encode_request, Request, Response, Server, Status, Target, MAX_FRAME,
};
use microvalue_runtime::Model;

use super::link::{Link, Transport};
use crate::policies::blob::step_seed;
use microvalue_sim::env::{panda_action, Action, EnvConfig, Observation, ReachEnv};
use microvalue_sim::evaluate::{run_episode, EpisodeOutcome};
use microvalue_sim::policy::{Policy, TaskSpec};
use microvalue_sim::scenario::Scenario;

/// The task's text as the wire carries it.
fn task_text(task: &TaskSpec) -> String {
    match task {
        TaskSpec::Reach => String::new(),
        TaskSpec::Regions { task, .. } => task.to_string(),
    }
}

/// Episode seed and step counter, shared by both controllers: the seeds and
/// the reset flag of each request.
#[derive(Debug, Clone, Copy, Default)]
struct Steps {
    episode_seed: u64,
    step: u64,
    reward: DvfReward,
}

impl Steps {
    fn starting(self, episode_seed: u64) -> Self {
        Steps {
            episode_seed,
            step: 0,
            ..self
        }
    }

    /// The request for `obs` under `task` (sequence 0: the sender numbers
    /// requests), the first of an episode marked so.
    fn next_request<'t>(
        &mut self,
        obs: &Observation,
        task: &TaskSpec,
        text: &'t str,
    ) -> Request<'t> {
        let seed = step_seed(self.episode_seed, self.step);
        let target = match task {
            TaskSpec::Reach => Target::Goal(obs.desired_goal.into()),
            TaskSpec::Regions { .. } => Target::Task(text),
        };
        let request = Request::new(0, seed, &obs.observation, target)
            .expect("6 values fit the wire's 16")
            .valuing(self.reward);
        self.step += 1;
        if self.step == 1 {
            request.starting_episode()
        } else {
            request
        }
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

/// The firmware in qemu as a controller (one qemu, one episode at a time).
pub struct PilPolicy {
    link: Link<Box<dyn Transport + Send>>,
    record: PilRecord,
    steps: Steps,
}

impl PilPolicy {
    /// A controller over `link` whose requests ask a DVF to value futures with `reward`.
    pub fn new(link: Link<Box<dyn Transport + Send>>, reward: DvfReward) -> Self {
        PilPolicy {
            link,
            record: PilRecord::default(),
            steps: Steps {
                reward,
                ..Steps::default()
            },
        }
    }

    /// The instructions per step and the first failure so far.
    pub fn record(&self) -> &PilRecord {
        &self.record
    }

    /// The link's recovery counts.
    pub fn link_stats(&self) -> super::link::LinkStats {
        self.link.stats()
    }
}

impl Policy for PilPolicy {
    fn reset(&mut self, seed: u64) {
        self.steps = self.steps.starting(seed);
    }

    fn act(&mut self, obs: &Observation, task: &TaskSpec) -> Action {
        let text = task_text(task);
        let request = self.steps.next_request(obs, task, &text);
        if self.record.error.is_some() {
            return [0.0; 3];
        }
        let outcome = self
            .link
            .exchange(&request)
            .map_err(|e| e.to_string())
            .and_then(checked)
            .and_then(|response| Ok((panda_action(&response.action)?, response.instructions)));
        match outcome {
            Ok((action, instructions)) => {
                self.record.instructions.push(instructions);
                action
            }
            Err(error) => {
                self.record.error.get_or_insert(error);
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

/// The same protocol server as the firmware's, on a thread of its own that
/// owns the model and the scratch (as the device does) and answers the
/// frames this controller sends it.
pub struct InProcessPolicy {
    requests: mpsc::Sender<Vec<u8>>,
    responses: mpsc::Receiver<Vec<u8>>,
    sequence: u32,
    steps: Steps,
}

impl InProcessPolicy {
    /// A controller for `blob` whose requests ask a DVF to value futures with `reward`;
    /// fails if the blob does not load.
    pub fn new(blob: Vec<u8>, reward: DvfReward) -> Result<Self, microvalue_runtime::Error> {
        Model::from_bytes(&blob)?;
        let (requests, inbox) = mpsc::channel::<Vec<u8>>();
        let (outbox, responses) = mpsc::channel();
        std::thread::spawn(move || serve(&blob, inbox, outbox));
        Ok(InProcessPolicy {
            requests,
            responses,
            sequence: 0,
            steps: Steps {
                reward,
                ..Steps::default()
            },
        })
    }

    /// The full response to `request` (renumbered), through the request and
    /// response frames.
    pub fn exchange(&mut self, request: Request<'_>) -> Response {
        self.sequence = self.sequence.wrapping_add(1).max(1);
        let request = Request {
            sequence: self.sequence,
            ..request
        };
        let failure = Response::failure(self.sequence, Status::Runtime, 0);
        let mut frame = [0u8; MAX_FRAME];
        let Ok(len) = encode_request(&request, &mut frame) else {
            return failure;
        };
        let sent = self.requests.send(frame[..len - 1].to_vec());
        match sent.ok().and_then(|()| self.responses.recv().ok()) {
            Some(mut answer) => decode_response(&mut answer).unwrap_or(failure),
            None => failure,
        }
    }
}

/// The server loop of an [`InProcessPolicy`]'s thread: one response
/// frame (without its delimiter) per request frame, until the controller
/// is dropped.
fn serve(blob: &[u8], requests: mpsc::Receiver<Vec<u8>>, responses: mpsc::Sender<Vec<u8>>) {
    // The blob loaded in `new`.
    let Ok(model) = Model::from_bytes(blob) else {
        return;
    };
    let mut scratch = vec![0u8; Server::required_scratch(&model).unwrap_or(0)];
    let mut server = Server::new(&model, &mut scratch);
    let mut out = [0u8; MAX_FRAME];
    for mut frame in requests {
        let answer = server
            .answer(&mut frame, &mut out, |step| (step(), 0))
            .map_or_else(|_| Vec::new(), |len| out[..len - 1].to_vec());
        if responses.send(answer).is_err() {
            return;
        }
    }
}

impl Policy for InProcessPolicy {
    fn reset(&mut self, seed: u64) {
        self.steps = self.steps.starting(seed);
    }

    fn act(&mut self, obs: &Observation, task: &TaskSpec) -> Action {
        let text = task_text(task);
        let request = self.steps.next_request(obs, task, &text);
        // A failed step (an empty action) holds the arm still, as the device's failure does.
        panda_action(&self.exchange(request).action).unwrap_or([0.0; 3])
    }
}

/// Plays `episodes` episodes from `seed` one after another with one
/// controller (the device holds one episode's state at a time); episode
/// `i` is seeded as `evaluate::evaluate` seeds it.
pub fn evaluate_in_turn(
    controller: &mut dyn Policy,
    config: &EnvConfig,
    scenario: &Scenario,
    task: &TaskSpec,
    episodes: u64,
    seed: u64,
) -> Vec<EpisodeOutcome> {
    let mut env = ReachEnv::new(config.clone(), scenario.clone());
    if let TaskSpec::Regions { task, .. } = task {
        env.set_task(Some((**task).clone()));
    }
    (0..episodes)
        .map(|index| run_episode(&mut env, controller, task, seed, index))
        .collect()
}
