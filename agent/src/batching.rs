//! A batching queue in front of a policy: goal requests from any number of threads (HTTP and
//! gRPC decisions of any episode) are gathered into one backend call of at most `max_batch`
//! inputs, and each result goes back to its caller.
//!
//! At most `workers` batches run at once (give the backend as many sessions). A caller that
//! finds nothing running and nobody queued runs its own batch on its own thread: no hand-off
//! to another thread and back, which cost a lone request two thread wake-ups (a fifth of its
//! time on one core). Otherwise it queues and sleeps, and the queue's worker threads take what
//! is queued when a slot is free, back to back while the queue is not empty, so under load a
//! slot does not wait for a thread to wake between batches. (Running on the caller's thread
//! whenever a slot is free, not only when nothing runs, measured worse at 4 concurrent
//! callers: the callers' threads then compete with the workers for the cores.) With
//! `max_wait` zero a batch is what is queued when it starts; a `max_wait` holds a batch that
//! is not full open that long, the lone caller's too, while requests that arrive meanwhile
//! join it (and the other slots wait for it). The queue is bounded by its callers: each waits
//! for its answer. A backend that runs one input per call (`Policy::batches` false) is given
//! batches of one: a batch would only make its first caller wait for the others.

use std::collections::VecDeque;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::features::PolicyInput;
use crate::policy::Policy;
use crate::AgentError;

/// Sizes of the queue (the server's `--max-batch`, `--batch-wait`, `--policy-workers`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchOptions {
    /// Inputs in one backend call at most.
    pub max_batch: usize,
    /// How long a batch of fewer than `max_batch` inputs waits for more (zero: it runs what is
    /// queued at once).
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

type GoalResult = Result<Vec<f32>, AgentError>;

/// One caller's request, shared between the caller and the runner of its batch.
struct Job {
    input: PolicyInput,
    answer: Mutex<Option<GoalResult>>,
    answered: Condvar,
}

type Batch = Vec<Arc<Job>>;

struct Queue {
    /// Callers waiting for a batch, in arrival order.
    waiting: VecDeque<Arc<Job>>,
    /// Batches running (at most `workers`).
    running: usize,
    /// A batch is held open for `max_wait`: new requests join it.
    gathering: bool,
    /// The queue is dropped: its workers end.
    closed: bool,
}

struct Shared {
    inner: Arc<dyn Policy>,
    options: BatchOptions,
    observer: Option<BatchObserver>,
    queue: Mutex<Queue>,
    /// Signalled when a worker can take a batch (callers queued and a slot free).
    work: Condvar,
    /// Signalled when a request joins the queue while a batch is held open.
    arrived: Condvar,
}

/// A [`Policy`] that batches concurrent calls into calls of `inner.goals`.
pub struct BatchingPolicy {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
}

impl BatchingPolicy {
    pub fn new(inner: Arc<dyn Policy>, mut options: BatchOptions, observer: Option<BatchObserver>) -> BatchingPolicy {
        if !inner.batches() {
            options.max_batch = 1;
        }
        options.max_batch = options.max_batch.max(1);
        options.workers = options.workers.max(1);
        let queue = Mutex::new(Queue { waiting: VecDeque::new(), running: 0, gathering: false, closed: false });
        let shared = Arc::new(Shared { inner, options, observer, queue, work: Condvar::new(), arrived: Condvar::new() });
        let workers = (0..options.workers)
            .map(|k| {
                let shared = shared.clone();
                std::thread::Builder::new().name(format!("policy-batch-{k}")).spawn(move || shared.work()).expect("spawn a policy worker")
            })
            .collect();
        BatchingPolicy { shared, workers }
    }
}

impl Drop for BatchingPolicy {
    fn drop(&mut self) {
        // nobody is queued (every caller borrows the queue until answered): the workers end
        self.shared.lock().closed = true;
        self.shared.work.notify_all();
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Queue> {
        self.queue.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn slot_free(&self, q: &Queue) -> bool {
        !q.gathering && q.running < self.options.workers
    }

    /// A worker: batches from the queue while it is not empty and a slot is free; until closed.
    fn work(&self) {
        let mut q = self.lock();
        loop {
            if q.closed {
                return;
            }
            if q.waiting.is_empty() || !self.slot_free(&q) {
                q = self.work.wait(q).unwrap_or_else(PoisonError::into_inner);
                continue;
            }
            q.running += 1;
            let first = self.next_batch(&mut q);
            let (g, batch) = self.gather(q, first);
            drop(g);
            self.run(batch);
            q = self.lock();
            q.running -= 1;
        }
    }

    /// Up to `max_batch` callers from the head of the queue; another worker is woken when more
    /// remain and a slot is free.
    fn next_batch(&self, q: &mut Queue) -> Batch {
        let n = q.waiting.len().min(self.options.max_batch);
        let batch = q.waiting.drain(..n).collect();
        if !q.waiting.is_empty() && self.slot_free(q) {
            self.work.notify_one();
        }
        batch
    }

    /// `batch` held open `max_wait` for more arrivals (none when `max_wait` is zero or the
    /// batch is full).
    fn gather<'a>(&'a self, mut q: MutexGuard<'a, Queue>, mut batch: Batch) -> (MutexGuard<'a, Queue>, Batch) {
        if self.options.max_wait.is_zero() || batch.len() >= self.options.max_batch {
            return (q, batch);
        }
        let deadline = Instant::now() + self.options.max_wait;
        q.gathering = true;
        while batch.len() < self.options.max_batch {
            if let Some(job) = q.waiting.pop_front() {
                batch.push(job);
                continue;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            q = self.arrived.wait_timeout(q, left).unwrap_or_else(PoisonError::into_inner).0;
        }
        q.gathering = false;
        if !q.waiting.is_empty() && self.slot_free(&q) {
            self.work.notify_one();
        }
        (q, batch)
    }

    /// One backend call; each caller of the batch gets its answer.
    fn run(&self, batch: Batch) {
        let inputs: Vec<&PolicyInput> = batch.iter().map(|j| &j.input).collect();
        match self.call(&inputs) {
            Ok(goals) => {
                for (job, goal) in batch.iter().zip(goals) {
                    job.answer(Ok(goal));
                }
            }
            Err(e) => {
                // every caller of the batch gets the same error a caller that ran alone gets
                for job in &batch {
                    job.answer(Err(e.clone()));
                }
            }
        }
    }

    /// One backend call: a goal per input, or the error of all of them.
    fn call(&self, inputs: &[&PolicyInput]) -> Result<Vec<Vec<f32>>, AgentError> {
        let n = inputs.len();
        // a panic in the backend fails this batch's callers, not the queue
        let goals = catch_unwind(AssertUnwindSafe(|| {
            if let Some(observe) = &self.observer {
                observe(n);
            }
            self.inner.goals(inputs)
        }))
        .unwrap_or_else(|_| Err(AgentError::Runtime("the policy panicked".into())))?;
        if goals.len() != n {
            return Err(AgentError::Runtime(format!("the policy returned {} goals for {n} inputs", goals.len())));
        }
        Ok(goals)
    }

    /// A slot ends: a worker is woken when callers queued meanwhile.
    fn release(&self) {
        let mut q = self.lock();
        q.running -= 1;
        if !q.waiting.is_empty() && self.slot_free(&q) {
            self.work.notify_one();
        }
    }
}

impl Job {
    fn of(input: &PolicyInput) -> Arc<Job> {
        Arc::new(Job { input: input.clone(), answer: Mutex::new(None), answered: Condvar::new() })
    }

    fn answer(&self, answer: GoalResult) {
        *self.answer.lock().unwrap_or_else(PoisonError::into_inner) = Some(answer);
        self.answered.notify_one();
    }

    fn wait(&self) -> GoalResult {
        let mut answer = self.answer.lock().unwrap_or_else(PoisonError::into_inner);
        loop {
            if let Some(a) = answer.take() {
                return a;
            }
            answer = self.answered.wait(answer).unwrap_or_else(PoisonError::into_inner);
        }
    }
}

impl Policy for BatchingPolicy {
    fn goal(&self, input: &PolicyInput) -> Result<Vec<f32>, AgentError> {
        let s = &*self.shared;
        let mut q = s.lock();
        if q.running == 0 && q.waiting.is_empty() && s.slot_free(&q) {
            // nothing running: run at once, on this thread
            q.running += 1;
            if s.options.max_wait.is_zero() || s.options.max_batch == 1 {
                drop(q);
                let goal = s.call(&[input]).map(|mut goals| goals.remove(0));
                s.release();
                return goal;
            }
            // held open for others, who queue meanwhile
            let me = Job::of(input);
            let (g, batch) = s.gather(q, vec![me.clone()]);
            drop(g);
            s.run(batch);
            s.release();
            return me.wait();
        }
        let me = Job::of(input);
        q.waiting.push_back(me.clone());
        if q.gathering {
            s.arrived.notify_one();
        } else if s.slot_free(&q) {
            s.work.notify_one();
        }
        drop(q);
        me.wait()
    }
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
            let handles: Vec<_> = xs
                .iter()
                .map(|&x| {
                    let start = &start;
                    s.spawn(move || {
                        start.wait();
                        policy.goal(&input(x))
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        })
    }

    /// The queue's state once the runners of the last batches (which answer before they free
    /// their slot) are done: (running, waiting, gathering).
    fn settled(policy: &BatchingPolicy) -> (usize, usize, bool) {
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            let q = policy.shared.lock();
            if q.running == 0 || Instant::now() > deadline {
                return (q.running, q.waiting.len(), q.gathering);
            }
            drop(q);
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// 12 concurrent callers with batches of up to 4; the batch sizes the queue ran.
    fn twelve_callers(inner: Arc<Summing>) -> Vec<usize> {
        let sizes = Arc::new(Mutex::new(Vec::new()));
        let seen = sizes.clone();
        let policy = BatchingPolicy::new(
            inner,
            BatchOptions { max_batch: 4, max_wait: Duration::from_millis(5), workers: 1 },
            Some(Box::new(move |n| seen.lock().unwrap().push(n))),
        );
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
        assert_eq!(policy.goal(&input(2.0)).unwrap(), vec![3.0, 1.0], "a batch of one");
        assert_eq!(inner.calls.load(Ordering::SeqCst), 1);
        assert_eq!(settled(&policy), (0, 0, false));
    }

    #[test]
    fn a_panicking_batch_fails_its_callers_and_the_queue_goes_on() {
        let inner = summing(Some(7.0));
        let policy = BatchingPolicy::new(inner, BatchOptions { max_batch: 1, ..BatchOptions::default() }, None);
        let err = policy.goal(&input(7.0)).unwrap_err();
        assert!(err.to_string().contains("panicked"), "{err}");
        assert_eq!(policy.goal(&input(1.0)).unwrap()[0], 2.0);
    }

    #[test]
    fn a_panic_in_a_workers_batch_fails_that_batch_only() {
        // a caller with a slow input runs alone; the others queue, and the worker's batches of
        // two hold the failing input in one of them
        let inner = summing(Some(7.0));
        let policy = BatchingPolicy::new(inner.clone(), BatchOptions { max_batch: 2, max_wait: Duration::ZERO, workers: 1 }, None);
        let xs = [2.0, 3.0, 7.0, 5.0];
        let goals = std::thread::scope(|s| {
            let alone = s.spawn(|| policy.goal(&input(1.0)));
            std::thread::sleep(Duration::from_millis(5)); // within its 20 ms call: the others queue
            let goals = run_concurrently(&policy, &xs);
            assert_eq!(alone.join().unwrap().unwrap()[0], 2.0);
            goals
        });
        let failed: Vec<f32> = xs.iter().zip(&goals).filter(|(_, g)| g.is_err()).map(|(x, _)| *x).collect();
        assert!(failed.contains(&7.0) && failed.len() <= 2, "only the failing input's batch fails: {failed:?}");
        for g in goals.iter().filter_map(|g| g.as_ref().err()) {
            assert!(g.to_string().contains("panicked"), "{g}");
        }
        assert_eq!(settled(&policy), (0, 0, false), "the slot of the failed batch is free again");
        assert_eq!(policy.goal(&input(1.0)).unwrap()[0], 2.0, "the queue goes on");
        drop(policy); // the worker that ran the batches ends
        assert_eq!(Arc::strong_count(&inner), 1);
    }

    #[test]
    fn a_caller_that_finds_nothing_running_runs_on_its_own_thread() {
        /// Records the thread of each backend call.
        struct OnWhichThread(Mutex<Vec<std::thread::ThreadId>>);
        impl Policy for OnWhichThread {
            fn goal(&self, input: &PolicyInput) -> Result<Vec<f32>, AgentError> {
                Ok(self.goals(&[input])?.remove(0))
            }
            fn goals(&self, inputs: &[&PolicyInput]) -> Result<Vec<Vec<f32>>, AgentError> {
                self.0.lock().unwrap().push(std::thread::current().id());
                Ok(inputs.iter().map(|i| vec![i.features[0]]).collect())
            }
        }
        let inner = Arc::new(OnWhichThread(Mutex::new(Vec::new())));
        let policy = BatchingPolicy::new(inner.clone(), BatchOptions::default(), None);
        assert_eq!(policy.goal(&input(1.0)).unwrap(), vec![1.0]);
        let other = std::thread::spawn({
            let policy = Arc::new(policy);
            move || {
                policy.goal(&input(2.0)).unwrap();
                std::thread::current().id()
            }
        })
        .join()
        .unwrap();
        assert_eq!(*inner.0.lock().unwrap(), vec![std::thread::current().id(), other], "each call ran on its caller's thread");
    }

    /// Counts the backend calls running at once.
    struct Overlap {
        now: AtomicUsize,
        most: AtomicUsize,
    }

    impl Policy for Overlap {
        fn goal(&self, input: &PolicyInput) -> Result<Vec<f32>, AgentError> {
            Ok(self.goals(&[input])?.remove(0))
        }
        fn goals(&self, inputs: &[&PolicyInput]) -> Result<Vec<Vec<f32>>, AgentError> {
            let now = self.now.fetch_add(1, Ordering::SeqCst) + 1;
            self.most.fetch_max(now, Ordering::SeqCst);
            std::thread::sleep(Duration::from_millis(10));
            self.now.fetch_sub(1, Ordering::SeqCst);
            Ok(inputs.iter().map(|i| vec![i.features[0]]).collect())
        }
        fn batches(&self) -> bool {
            true // else the queue gives it batches of one, and no batch is held open
        }
    }

    #[test]
    fn at_most_workers_batches_run_at_once_and_every_caller_is_answered() {
        let inner = Arc::new(Overlap { now: AtomicUsize::new(0), most: AtomicUsize::new(0) });
        let policy = BatchingPolicy::new(inner.clone(), BatchOptions { max_batch: 2, max_wait: Duration::ZERO, workers: 2 }, None);
        let xs: Vec<f32> = (0..24).map(|k| k as f32).collect();
        // several rounds, so that slots pass from caller to caller many times
        for _ in 0..3 {
            let goals = run_concurrently(&policy, &xs);
            for (x, g) in xs.iter().zip(&goals) {
                assert_eq!(g.as_ref().unwrap(), &vec![*x], "each caller gets the goal of its own input");
            }
        }
        let most = inner.most.load(Ordering::SeqCst);
        // 24 callers of 10 ms batches of two: the two slots overlap, and never a third
        assert_eq!(most, 2, "backend calls at once with two workers");
        assert_eq!(settled(&policy), (0, 0, false), "every slot is free again and nobody is left queued");
    }

    #[test]
    fn held_open_batches_with_several_slots_answer_every_caller() {
        let inner = Arc::new(Overlap { now: AtomicUsize::new(0), most: AtomicUsize::new(0) });
        let sizes = Arc::new(Mutex::new(Vec::new()));
        let seen = sizes.clone();
        let options = BatchOptions { max_batch: 2, max_wait: Duration::from_millis(20), workers: 3 };
        let policy = BatchingPolicy::new(inner.clone(), options, Some(Box::new(move |n| seen.lock().unwrap().push(n))));
        let xs: Vec<f32> = (0..9).map(|k| k as f32).collect();
        let goals = run_concurrently(&policy, &xs);
        for (x, g) in xs.iter().zip(&goals) {
            assert_eq!(g.as_ref().unwrap(), &vec![*x]);
        }
        let sizes = sizes.lock().unwrap().clone();
        assert!(sizes.contains(&2) && sizes.iter().sum::<usize>() == 9, "held-open batches filled up: {sizes:?}");
        assert_eq!(settled(&policy), (0, 0, false), "every slot is free again and nobody is left queued");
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
