//! A batching queue in front of a policy: goal requests from any number of threads (HTTP and
//! gRPC decisions of any episode) are gathered into one backend call of at most `max_batch`
//! inputs, and each result goes back to its caller.
//!
//! A worker takes what is queued when it is free, so with `max_wait` zero a lone request pays
//! no wait and requests that arrive while a batch runs form the next one; a `max_wait` holds a
//! batch that is not full open that long (a lone request then waits it out, and the other
//! workers wait for the gathering one). `workers` batches run at once (give the backend as
//! many sessions). The queue is bounded by its callers: each waits for its answer. A backend
//! that runs one input per call (`Policy::batches` false) is given batches of one: a batch
//! would only make its first caller wait for the others.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, SyncSender, TryRecvError};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use crate::features::PolicyInput;
use crate::policy::Policy;
use crate::AgentError;

/// Sizes of the queue (the server's `--max-batch`, `--batch-wait`, `--policy-workers`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchOptions {
    /// Inputs in one backend call at most.
    pub max_batch: usize,
    /// How long a worker holding fewer than `max_batch` inputs waits for more (zero: it runs
    /// what is queued at once).
    pub max_wait: Duration,
    /// Batches that run at once.
    pub workers: usize,
}

impl Default for BatchOptions {
    fn default() -> Self {
        BatchOptions { max_batch: 4, max_wait: Duration::ZERO, workers: 1 }
    }
}

/// Called with the size of every batch run (the server's metrics histogram).
pub type BatchObserver = Box<dyn Fn(usize) + Send + Sync>;

struct Job {
    input: PolicyInput,
    reply: SyncSender<Result<Vec<f32>, AgentError>>,
}

/// A [`Policy`] that batches concurrent calls into calls of `inner.goals`.
pub struct BatchingPolicy {
    /// None only while dropping: closing it ends the workers.
    queue: Option<Sender<Job>>,
    workers: Vec<std::thread::JoinHandle<()>>,
}

impl BatchingPolicy {
    pub fn new(inner: Arc<dyn Policy>, mut options: BatchOptions, observer: Option<BatchObserver>) -> BatchingPolicy {
        if !inner.batches() {
            options.max_batch = 1;
        }
        let (tx, rx) = mpsc::channel::<Job>();
        let rx = Arc::new(Mutex::new(rx));
        let observer = Arc::new(observer);
        let workers = (0..options.workers.max(1))
            .map(|k| {
                let (inner, rx, observer) = (inner.clone(), rx.clone(), observer.clone());
                std::thread::Builder::new()
                    .name(format!("policy-batch-{k}"))
                    .spawn(move || work(&*inner, &rx, options, (*observer).as_deref()))
                    .expect("spawn a policy worker")
            })
            .collect();
        BatchingPolicy { queue: Some(tx), workers }
    }
}

impl Drop for BatchingPolicy {
    fn drop(&mut self) {
        // closing the queue ends the workers once they have answered what they hold
        self.queue.take();
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

impl Policy for BatchingPolicy {
    fn goal(&self, input: &PolicyInput) -> Result<Vec<f32>, AgentError> {
        let (reply, answer) = mpsc::sync_channel(1);
        let job = Job { input: input.clone(), reply };
        if !self.queue.as_ref().is_some_and(|q| q.send(job).is_ok()) {
            return Err(AgentError::Runtime("the policy queue is closed".into()));
        }
        answer.recv().map_err(|_| AgentError::Runtime("the policy worker stopped before answering".into()))?
    }
}

/// One worker: take a batch, run it, answer each caller; until the queue closes.
fn work(inner: &dyn Policy, rx: &Mutex<Receiver<Job>>, options: BatchOptions, observer: Option<&(dyn Fn(usize) + Send + Sync)>) {
    while let Some(batch) = take_batch(rx, options) {
        let n = batch.len();
        if let Some(observe) = observer {
            observe(n);
        }
        let result = {
            let inputs: Vec<&PolicyInput> = batch.iter().map(|j| &j.input).collect();
            // a panic in the backend fails this batch's callers, not the worker
            catch_unwind(AssertUnwindSafe(|| inner.goals(&inputs))).unwrap_or_else(|_| Err(AgentError::Runtime("the policy panicked".into())))
        };
        match result {
            Ok(goals) if goals.len() == n => {
                for (job, goal) in batch.into_iter().zip(goals) {
                    let _ = job.reply.send(Ok(goal));
                }
            }
            Ok(goals) => answer_all(batch, &format!("the policy returned {} goals for {n} inputs", goals.len())),
            Err(e) => answer_all(batch, &e.to_string()),
        }
    }
}

fn answer_all(batch: Vec<Job>, msg: &str) {
    for job in batch {
        let _ = job.reply.send(Err(AgentError::Runtime(msg.to_string())));
    }
}

/// The next batch: the first job (waiting for it), then what is queued, up to `max_batch`,
/// waiting at most `max_wait` for more. None when the queue is closed and empty.
fn take_batch(rx: &Mutex<Receiver<Job>>, options: BatchOptions) -> Option<Vec<Job>> {
    // one worker gathers at a time; the others wait here for the next batch
    let rx = rx.lock().unwrap_or_else(PoisonError::into_inner);
    let mut batch = vec![rx.recv().ok()?];
    let deadline = Instant::now() + options.max_wait;
    while batch.len() < options.max_batch.max(1) {
        match rx.try_recv() {
            Ok(job) => batch.push(job),
            Err(TryRecvError::Disconnected) => break,
            Err(TryRecvError::Empty) => {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    break;
                }
                match rx.recv_timeout(left) {
                    Ok(job) => batch.push(job),
                    Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => break,
                }
            }
        }
    }
    Some(batch)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Barrier;

    /// Goal = [sum of the features, batch size]; counts its calls; sleeps so that callers pile up.
    struct Summing {
        calls: AtomicUsize,
        fail_on: Option<f32>,
        batches: bool,
    }

    fn summing(fail_on: Option<f32>) -> Arc<Summing> {
        Arc::new(Summing { calls: AtomicUsize::new(0), fail_on, batches: true })
    }

    impl Policy for Summing {
        fn goal(&self, input: &PolicyInput) -> Result<Vec<f32>, AgentError> {
            Ok(self.goals(&[input])?.remove(0))
        }
        fn goals(&self, inputs: &[&PolicyInput]) -> Result<Vec<Vec<f32>>, AgentError> {
            self.calls.fetch_add(1, Ordering::SeqCst);
            std::thread::sleep(Duration::from_millis(20));
            if inputs.iter().any(|i| Some(i.features[0]) == self.fail_on) {
                panic!("bad input");
            }
            Ok(inputs.iter().map(|i| vec![i.features.iter().sum(), inputs.len() as f32]).collect())
        }
        fn batches(&self) -> bool {
            self.batches
        }
    }

    fn input(x: f32) -> PolicyInput {
        PolicyInput { features: vec![x, 1.0], adjacency: vec![1.0], topology: vec![0.0] }
    }

    fn run_concurrently(policy: &BatchingPolicy, xs: &[f32]) -> Vec<Result<Vec<f32>, AgentError>> {
        let start = Barrier::new(xs.len());
        std::thread::scope(|s| {
            let handles: Vec<_> = xs.iter().map(|&x| {
                let start = &start;
                s.spawn(move || {
                    start.wait();
                    policy.goal(&input(x))
                })
            }).collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        })
    }

    /// 12 concurrent callers with batches of up to 4; the batch sizes the queue ran.
    fn twelve_callers(inner: Arc<Summing>) -> Vec<usize> {
        let sizes = Arc::new(Mutex::new(Vec::new()));
        let seen = sizes.clone();
        let policy = BatchingPolicy::new(inner, BatchOptions { max_batch: 4, max_wait: Duration::from_millis(5), workers: 1 }, Some(Box::new(move |n| seen.lock().unwrap().push(n))));
        let xs: Vec<f32> = (0..12).map(|k| k as f32 * 10.0).collect();
        let goals = run_concurrently(&policy, &xs);
        for (x, g) in xs.iter().zip(&goals) {
            assert_eq!(g.as_ref().unwrap()[0], x + 1.0, "each caller gets the goal of its own input");
        }
        let sizes = sizes.lock().unwrap().clone();
        sizes
    }

    #[test]
    fn concurrent_callers_share_backend_calls_and_each_gets_its_own_goal() {
        let inner = summing(None);
        let sizes = twelve_callers(inner.clone());
        assert_eq!(sizes.iter().sum::<usize>(), 12);
        assert!(sizes.iter().all(|&n| n <= 4), "no batch above max_batch: {sizes:?}");
        assert!(inner.calls.load(Ordering::SeqCst) < 12, "callers that wait together share a call: {sizes:?}");
        assert_eq!(inner.calls.load(Ordering::SeqCst), sizes.len());
    }

    #[test]
    fn a_backend_without_batches_gets_one_input_per_call() {
        let inner = Arc::new(Summing { calls: AtomicUsize::new(0), fail_on: None, batches: false });
        let sizes = twelve_callers(inner.clone());
        assert_eq!(sizes, vec![1; 12]);
        assert_eq!(inner.calls.load(Ordering::SeqCst), 12);
    }

    #[test]
    fn a_lone_caller_runs_alone_and_at_once() {
        let inner = summing(None);
        let policy = BatchingPolicy::new(inner.clone(), BatchOptions::default(), None);
        let t = Instant::now();
        assert_eq!(policy.goal(&input(2.0)).unwrap(), vec![3.0, 1.0]);
        assert!(t.elapsed() < Duration::from_secs(5));
        assert_eq!(inner.calls.load(Ordering::SeqCst), 1);
    }

    #[test]
    fn a_panicking_batch_fails_its_callers_and_the_worker_goes_on() {
        let inner = summing(Some(7.0));
        let policy = BatchingPolicy::new(inner, BatchOptions { max_batch: 1, ..BatchOptions::default() }, None);
        let err = policy.goal(&input(7.0)).unwrap_err();
        assert!(err.to_string().contains("panicked"), "{err}");
        assert_eq!(policy.goal(&input(1.0)).unwrap()[0], 2.0);
    }

    #[test]
    fn dropping_the_queue_stops_its_workers() {
        let inner = summing(None);
        let policy = BatchingPolicy::new(inner.clone(), BatchOptions { workers: 3, ..BatchOptions::default() }, None);
        assert!(policy.goal(&input(1.0)).is_ok());
        drop(policy); // joins the three workers: the test would hang otherwise
        assert_eq!(Arc::strong_count(&inner), 1, "the workers released the backend");
    }
}
