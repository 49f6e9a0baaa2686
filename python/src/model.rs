//! `microvalue.Model`: a model blob acting through the runtime's controllers, the code the
//! firmware runs.
//!
//! A controller borrows its blob and its scratch, and a DVF's remembers the episode's last
//! observations between steps, so it must outlive one call. It lives on a thread of its own
//! that owns the blob's copy and the scratch; `act` hands it one request at a time and waits
//! for the answer with the GIL released.
use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};

use microvalue_export::acting::with_controller;
use microvalue_export::inspect::BlobSummary;
use microvalue_runtime::control::{Action, DvfReward, Objective};
use microvalue_runtime::format::ControllerDesc;
use microvalue_runtime::task::TaskExpr;
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike1, PyArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyList};

use crate::error::{io, refused};

/// What one `act` asks of the controller thread.
struct Request {
    observation: Vec<f32>,
    objective: Target,
    /// The sampler noise; `None`: the step's number since the last reset.
    seed: Option<u64>,
    reset: bool,
}

/// A goal or a task, owned so that it can cross to the controller thread.
enum Target {
    Goal(Vec<f32>),
    Task(TaskExpr),
}

/// The two ends of the controller thread's channels, used under one lock so that answers
/// pair with their requests.
struct Link {
    requests: Sender<Request>,
    answers: Receiver<Result<Action, String>>,
}

/// A model blob (`microvalue export`): its controller, its networks and its description.
///
/// `Model(source, reward="dense")` loads `source`, a path or the blob's bytes, with every
/// check of the runtime (magic, version, checksum, capacities, consistency). `reward` is the
/// one a Diffusion Value Function values its sampled futures with: `"dense"` (minus the
/// distance to the goal), `"sparse"` (reached or not) or `"learned"` (the blob's reward
/// network, exported with `--learned-reward`); a World Value Function ignores it.
#[pyclass(frozen, module = "microvalue")]
pub struct Model {
    blob: Arc<[u8]>,
    observation_dim: usize,
    goal_dim: usize,
    action_dim: usize,
    /// The action table, row after row.
    action_table: Vec<f32>,
    /// The controller thread; `None` for a blob without a controller section.
    link: Option<Mutex<Link>>,
    /// The process the controller thread runs in: a forked child has no such thread.
    process: u32,
}

/// The blob `source` names: its bytes, or the file at its path.
fn blob_of(source: &Bound<'_, PyAny>) -> PyResult<Vec<u8>> {
    if let Ok(bytes) = source.cast::<PyBytes>() {
        return Ok(bytes.as_bytes().to_vec());
    }
    let path: PathBuf = source.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err("Model(source): a path or the blob's bytes")
    })?;
    std::fs::read(&path).map_err(|e| io(&path, &e))
}

fn reward_of(name: &str) -> PyResult<DvfReward> {
    match name {
        "dense" => Ok(DvfReward::Dense),
        "sparse" => Ok(DvfReward::Sparse),
        "learned" => Ok(DvfReward::Learned),
        other => Err(refused(format!(
            "reward {other:?}: expected \"dense\", \"sparse\" or \"learned\""
        ))),
    }
}

/// Starts the controller thread of `blob`; the error is why it cannot act.
fn spawn_controller(blob: Arc<[u8]>, reward: DvfReward) -> Result<Mutex<Link>, String> {
    let (requests, inbox) = mpsc::channel::<Request>();
    let (outbox, answers) = mpsc::channel();
    let (ready_tx, ready) = mpsc::channel::<Result<(), String>>();
    std::thread::Builder::new()
        .name("microvalue-controller".into())
        .spawn(move || serve(&blob, reward, &ready_tx, &inbox, &outbox))
        .map_err(|e| format!("starting the controller thread: {e}"))?;
    match ready.recv() {
        Ok(Ok(())) => Ok(Mutex::new(Link { requests, answers })),
        Ok(Err(e)) => Err(e),
        Err(_) => Err("the controller thread stopped while starting".into()),
    }
}

/// The controller thread: builds the controller, says so on `ready`, then answers each
/// request until the `Model` is dropped (its sender with it).
fn serve(
    blob: &[u8],
    reward: DvfReward,
    ready: &Sender<Result<(), String>>,
    inbox: &Receiver<Request>,
    outbox: &Sender<Result<Action, String>>,
) {
    let served = microvalue_runtime::Model::from_bytes(blob)
        .map_err(microvalue_export::ExportError::from)
        .and_then(|model| {
            with_controller(&model, reward, |controller| {
                let _ = ready.send(Ok(()));
                // Steps since the last reset, the default seed (as `microvalue act` counts).
                let mut step = 0u64;
                for request in inbox {
                    if request.reset {
                        controller.reset();
                        step = 0;
                    }
                    let objective = match &request.objective {
                        Target::Goal(goal) => Objective::Goal(goal),
                        Target::Task(task) => Objective::Task(task),
                    };
                    let seed = request.seed.unwrap_or(step);
                    let answer = controller
                        .act(&request.observation, objective, seed)
                        .map_err(|e| e.to_string());
                    if answer.is_ok() {
                        step += 1;
                    }
                    if outbox.send(answer).is_err() {
                        break;
                    }
                }
                Ok(())
            })
        });
    if let Err(e) = served {
        // Before the controller existed: the constructor waits for this. (After it, the
        // constructor has its answer and nobody reads this one.)
        let _ = ready.send(Err(e.to_string()));
    }
}

/// `values` as numbers of `width`, or the error naming `what`.
fn numbers(
    values: PyArrayLike1<'_, f32, AllowTypeChange>,
    what: &str,
    width: usize,
) -> PyResult<Vec<f32>> {
    let values = values
        .as_slice()
        .map_or_else(|_| values.as_array().to_vec(), <[f32]>::to_vec);
    if values.len() != width {
        return Err(refused(format!(
            "the {what} has {} numbers, the model needs {width}",
            values.len()
        )));
    }
    Ok(values)
}

#[pymethods]
impl Model {
    #[new]
    #[pyo3(signature = (source, reward = "dense"))]
    fn new(py: Python<'_>, source: &Bound<'_, PyAny>, reward: &str) -> PyResult<Self> {
        let reward = reward_of(reward)?;
        let blob: Arc<[u8]> = blob_of(source)?.into();
        let model = microvalue_runtime::Model::from_bytes(&blob)
            .map_err(|e| refused(format!("not a valid model blob: {e}")))?;
        let meta = model.metadata();
        let (observation_dim, goal_dim, action_dim) = (
            usize::from(meta.observation_dim),
            usize::from(meta.goal_dim),
            usize::from(meta.action_dim),
        );
        let actions = model.actions();
        let action_table: Vec<f32> = (0..actions.len())
            .flat_map(|i| actions.get(i).into_iter().flatten())
            .collect();
        let has_controller = !matches!(model.controller(), ControllerDesc::None);
        drop(model);
        let link = if has_controller {
            let blob = Arc::clone(&blob);
            Some(
                py.detach(|| spawn_controller(blob, reward))
                    .map_err(refused)?,
            )
        } else {
            None
        };
        Ok(Self {
            blob,
            observation_dim,
            goal_dim,
            action_dim,
            action_table,
            link,
            process: std::process::id(),
        })
    }

    /// Chooses an action for `observation` and exactly one of `goal` (a point of the goal
    /// space, `goal_dim` numbers) and `task` (a region expression such as `"A|B"` or
    /// `"A&!C"`). `seed` is a DVF's sampler noise (default: the step's number since the last
    /// reset, as `microvalue act` draws it); `reset=True` starts a new episode first (a DVF
    /// remembers the episode's last observations). Returns `(index, action, value)`: the
    /// action table's entry, its vector (float32) and the value the choice maximised.
    #[pyo3(signature = (observation, goal = None, task = None, seed = None, reset = false))]
    fn act<'py>(
        &self,
        py: Python<'py>,
        observation: PyArrayLike1<'py, f32, AllowTypeChange>,
        goal: Option<PyArrayLike1<'py, f32, AllowTypeChange>>,
        task: Option<&str>,
        seed: Option<u64>,
        reset: bool,
    ) -> PyResult<(usize, Bound<'py, PyArray1<f32>>, f32)> {
        let observation = numbers(observation, "observation", self.observation_dim)?;
        let objective = match (goal, task) {
            (Some(goal), None) => Target::Goal(numbers(goal, "goal", self.goal_dim)?),
            (None, Some(text)) => Target::Task(
                TaskExpr::parse(text).map_err(|e| refused(format!("task {text:?}: {e}")))?,
            ),
            _ => return Err(refused("give exactly one of `goal` and `task`")),
        };
        let link = self
            .link
            .as_ref()
            .ok_or_else(|| refused("the blob holds networks but no controller to act with"))?;
        if std::process::id() != self.process {
            return Err(PyRuntimeError::new_err(
                "this Model was made before the process forked, and its controller thread \
                 stayed in the parent: make the Model in the child process",
            ));
        }
        let request = Request {
            observation,
            objective,
            seed,
            reset,
        };
        let answer = py.detach(|| {
            let link = link
                .lock()
                .map_err(|_| "the controller lock is poisoned".to_string())?;
            link.requests
                .send(request)
                .map_err(|_| "the controller thread has stopped".to_string())?;
            link.answers
                .recv()
                .map_err(|_| "the controller thread has stopped".to_string())?
        });
        let action = answer.map_err(refused)?;
        Ok((
            action.index,
            PyArray1::from_slice(py, &action.vector),
            action.value,
        ))
    }

    /// Runs the network called `network` on `inputs` (one float array per input, in order)
    /// and returns its outputs, a list of float32 arrays. The names and widths are in
    /// `info()["networks"]`.
    fn run<'py>(
        &self,
        py: Python<'py>,
        network: &str,
        inputs: Vec<PyArrayLike1<'py, f32, AllowTypeChange>>,
    ) -> PyResult<Bound<'py, PyList>> {
        let model = microvalue_runtime::Model::from_bytes(&self.blob).map_err(refused)?;
        let net = model
            .network(network)
            .map_err(|e| refused(format!("network {network:?}: {e}")))?;
        if inputs.len() != net.input_count() {
            return Err(refused(format!(
                "network {network:?} takes {} inputs, {} given",
                net.input_count(),
                inputs.len()
            )));
        }
        let mut scratch = vec![0u8; net.scratch_len()];
        let mut executor = net.executor(&mut scratch).map_err(refused)?;
        for (i, input) in inputs.into_iter().enumerate() {
            let width = net.input_len(i).map_err(refused)?;
            let values = numbers(input, &format!("input {i} of {network:?}"), width)?;
            executor.set_input(i, &values).map_err(refused)?;
        }
        executor.run().map_err(refused)?;
        let outputs = PyList::empty(py);
        for i in 0..net.output_count() {
            let mut out = vec![0.0f32; net.output_len(i).map_err(refused)?];
            executor.read_output(i, &mut out).map_err(refused)?;
            outputs.append(PyArray1::from_vec(py, out))?;
        }
        Ok(outputs)
    }

    /// What `microvalue inspect --json` shows, as a dict: header, producer, widths, networks
    /// (names, input and output widths, ops, scratch), sampler and controller.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let summary = BlobSummary::of(&self.blob).map_err(refused)?;
        let text = serde_json::to_string(&summary).map_err(refused)?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// Width of an observation.
    #[getter]
    fn observation_dim(&self) -> usize {
        self.observation_dim
    }

    /// Width of a goal.
    #[getter]
    fn goal_dim(&self) -> usize {
        self.goal_dim
    }

    /// Width of an action.
    #[getter]
    fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// The action table: one row per entry, `action_dim` columns (float32).
    #[getter]
    fn action_table<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let rows = self.action_table.len() / self.action_dim.max(1);
        PyArray1::from_slice(py, &self.action_table).reshape([rows, self.action_dim])
    }

    fn __repr__(&self) -> String {
        format!(
            "Model(observation {}, goal {}, action {}, {} bytes)",
            self.observation_dim,
            self.goal_dim,
            self.action_dim,
            self.blob.len()
        )
    }
}

/// Adds `Model` to the module.
pub fn register(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add_class::<Model>()
}
