//! The goal policy behind a trait, and its ONNX Runtime backend (`ort`, ONNX Runtime loaded
//! at run time from the library the `onnxruntime` PyPI wheel ships).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, OnceLock, PoisonError, TryLockError};

use ort::session::Session;
use ort::value::TensorRef;

use crate::features::PolicyInput;
use crate::model::ModelMeta;
use crate::AgentError;

/// Maps the policy input to a goal in [-1, 1]^goal_dim (deterministic at serving time).
pub trait Policy: Send + Sync {
    fn goal(&self, input: &PolicyInput) -> Result<Vec<f32>, AgentError>;

    /// The goals of several inputs, in order: one backend call where the backend can batch
    /// (see [`crate::batching`]), else one call each.
    fn goals(&self, inputs: &[&PolicyInput]) -> Result<Vec<Vec<f32>>, AgentError> {
        inputs.iter().map(|i| self.goal(i)).collect()
    }

    /// Whether [`Policy::goals`] runs several inputs in one call (else batching them only
    /// makes the first caller wait for the others).
    fn batches(&self) -> bool {
        false
    }
}

/// How the ONNX policy runs: sessions of the same graph that may run at once (one per thread
/// that calls the policy concurrently: a session runs one call at a time), and ONNX Runtime's
/// intra-op threads per session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OnnxOptions {
    pub sessions: usize,
    pub intra_threads: usize,
}

impl Default for OnnxOptions {
    fn default() -> Self {
        OnnxOptions { sessions: 1, intra_threads: 1 }
    }
}

static ORT_ENV: OnceLock<Result<ort::environment::Environment, String>> = OnceLock::new();

/// Where the ONNX Runtime library is looked for: `ORT_DYLIB_PATH`, then the wheel installed
/// in `./.venv` (the README's set-up), then the folder of the executable (the Docker image).
pub fn find_onnxruntime() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH") {
        return Some(PathBuf::from(p));
    }
    let mut roots: Vec<PathBuf> = vec![PathBuf::from(".venv")];
    if let Ok(exe) = std::env::current_exe() {
        if let Some(dir) = exe.parent() {
            roots.push(dir.to_path_buf());
            // target/{debug,release}/deps/.. -> repo root
            for up in dir.ancestors().take(4) {
                roots.push(up.join(".venv"));
            }
        }
    }
    for root in roots {
        if let Some(found) = search_lib(&root) {
            return Some(found);
        }
    }
    None
}

fn search_lib(root: &Path) -> Option<PathBuf> {
    let direct = root.join("libonnxruntime.so");
    if direct.exists() {
        return Some(direct);
    }
    let lib = root.join("lib");
    for py in std::fs::read_dir(&lib).ok()?.flatten() {
        let capi = py.path().join("site-packages/onnxruntime/capi");
        if let Ok(entries) = std::fs::read_dir(&capi) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with("libonnxruntime.so") {
                    return Some(e.path());
                }
            }
        }
    }
    None
}

/// The process-wide ONNX Runtime environment.
pub fn ort_environment() -> Result<&'static ort::environment::Environment, AgentError> {
    let r = ORT_ENV.get_or_init(|| {
        let path = find_onnxruntime().ok_or_else(|| {
            "ONNX Runtime library not found: run `python3 -m venv .venv && .venv/bin/pip install onnxruntime==1.32.0` \
             or set ORT_DYLIB_PATH to libonnxruntime.so"
                .to_string()
        })?;
        let builder = ort::init_from(&path).map_err(|e| format!("cannot load ONNX Runtime from {}: {e}", path.display()))?;
        builder.with_name("gridagent").build().map_err(|e| format!("cannot start ONNX Runtime: {e}"))
    });
    r.as_ref().map_err(|e| AgentError::Runtime(e.clone()))
}

/// A policy in an ONNX file run by ONNX Runtime, on `OnnxOptions::sessions` sessions.
pub struct OnnxPolicy {
    sessions: Vec<Mutex<Session>>,
    /// Where the next caller that finds every session busy waits.
    next: AtomicUsize,
    /// Whether the graph's inputs have a free batch axis (`python -m train.export` writes one;
    /// older files are fixed at one observation and are run one call per input).
    batch_axis: bool,
    names: [String; 3],
    shapes: [Vec<usize>; 3],
    output: String,
    goal_dim: usize,
}

impl OnnxPolicy {
    pub fn load(path: &Path, meta: &ModelMeta) -> Result<OnnxPolicy, AgentError> {
        OnnxPolicy::load_with(path, meta, OnnxOptions::default())
    }

    pub fn load_with(path: &Path, meta: &ModelMeta, options: OnnxOptions) -> Result<OnnxPolicy, AgentError> {
        let env = ort_environment()?;
        let model_err = |msg: String| AgentError::Model { path: path.to_path_buf(), msg };
        if !path.exists() {
            return Err(model_err("no such file".into()));
        }
        let mut sessions = Vec::new();
        for _ in 0..options.sessions.max(1) {
            let builder = Session::builder(env).map_err(|e| model_err(e.to_string()))?;
            let mut builder = builder.with_intra_threads(options.intra_threads.max(1)).map_err(|e| model_err(e.to_string()))?;
            sessions.push(builder.commit_from_file(path).map_err(|e| model_err(e.to_string()))?);
        }
        let session = &sessions[0];
        let ins: Vec<String> = session.inputs().iter().map(|i| i.name().to_string()).collect();
        for t in &meta.onnx.inputs {
            if !ins.contains(&t.name) {
                return Err(model_err(format!("no input `{}` in the ONNX graph (it has {ins:?})", t.name)));
            }
        }
        let outs: Vec<String> = session.outputs().iter().map(|o| o.name().to_string()).collect();
        if !outs.contains(&meta.onnx.output.name) {
            return Err(model_err(format!("no output `{}` in the ONNX graph (it has {outs:?})", meta.onnx.output.name)));
        }
        // a free first dimension (-1) on every input
        let batch_axis = session.inputs().iter().all(|i| i.dtype().tensor_shape().is_some_and(|s| s.first() == Some(&-1)));
        let i = &meta.onnx.inputs;
        Ok(OnnxPolicy {
            sessions: sessions.into_iter().map(Mutex::new).collect(),
            next: AtomicUsize::new(0),
            batch_axis,
            names: [i[0].name.clone(), i[1].name.clone(), i[2].name.clone()],
            shapes: [i[0].shape.clone(), i[1].shape.clone(), i[2].shape.clone()],
            output: meta.onnx.output.name.clone(),
            goal_dim: meta.goal.dim,
        })
    }

    /// A free session, else the next one in turn (waiting for it). A session whose holder
    /// panicked is used again: a call leaves nothing half-done in it that the next one reads.
    fn session(&self) -> MutexGuard<'_, Session> {
        for s in &self.sessions {
            match s.try_lock() {
                Ok(g) => return g,
                Err(TryLockError::Poisoned(p)) => return p.into_inner(),
                Err(TryLockError::WouldBlock) => continue,
            }
        }
        let k = self.next.fetch_add(1, Ordering::Relaxed) % self.sessions.len();
        self.sessions[k].lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// One ONNX Runtime call on `inputs` stacked along the batch axis.
    fn run(&self, inputs: &[&PolicyInput]) -> Result<Vec<Vec<f32>>, AgentError> {
        let rt = |e: ort::Error| AgentError::Runtime(e.to_string());
        let b = inputs.len();
        if b == 0 {
            return Ok(Vec::new());
        }
        let per = |k: usize| self.shapes[k][1..].iter().product::<usize>();
        if let Some((i, input)) =
            inputs.iter().enumerate().find(|(_, i)| i.features.len() != per(0) || i.adjacency.len() != per(1) || i.topology.len() != per(2))
        {
            return Err(AgentError::Runtime(format!(
                "policy input {i} has {} / {} / {} values, the model needs {} / {} / {}",
                input.features.len(),
                input.adjacency.len(),
                input.topology.len(),
                per(0),
                per(1),
                per(2)
            )));
        }
        let shape = |k: usize| -> Vec<usize> { std::iter::once(b).chain(self.shapes[k][1..].iter().copied()).collect() };
        let stack = |part: fn(&PolicyInput) -> &[f32]| -> Vec<f32> { inputs.iter().flat_map(|i| part(i).iter().copied()).collect() };
        let (fs, ads, ts);
        let (f, a, t): (&[f32], &[f32], &[f32]) = match inputs {
            [one] => (&one.features, &one.adjacency, &one.topology),
            _ => {
                fs = stack(|i| &i.features);
                ads = stack(|i| &i.adjacency);
                ts = stack(|i| &i.topology);
                (&fs, &ads, &ts)
            }
        };
        let x = TensorRef::from_array_view((shape(0), f)).map_err(rt)?;
        let a = TensorRef::from_array_view((shape(1), a)).map_err(rt)?;
        let t = TensorRef::from_array_view((shape(2), t)).map_err(rt)?;
        let mut session = self.session();
        let outputs =
            session.run(ort::inputs![self.names[0].as_str() => x, self.names[1].as_str() => a, self.names[2].as_str() => t]).map_err(rt)?;
        let (_, goal) = outputs[self.output.as_str()].try_extract_tensor::<f32>().map_err(rt)?;
        if goal.len() != b * self.goal_dim {
            return Err(AgentError::Runtime(format!(
                "the policy returned {} values for {b} inputs, the goal has {}",
                goal.len(),
                self.goal_dim
            )));
        }
        Ok(goal.chunks(self.goal_dim).map(<[f32]>::to_vec).collect())
    }
}

impl Policy for OnnxPolicy {
    fn goal(&self, input: &PolicyInput) -> Result<Vec<f32>, AgentError> {
        Ok(self.run(&[input])?.remove(0))
    }

    fn goals(&self, inputs: &[&PolicyInput]) -> Result<Vec<Vec<f32>>, AgentError> {
        if self.batch_axis {
            return self.run(inputs);
        }
        inputs.iter().map(|i| self.goal(i)).collect()
    }

    fn batches(&self) -> bool {
        self.batch_axis
    }
}
