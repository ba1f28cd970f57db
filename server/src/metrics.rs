//! Prometheus metrics: requests, latency, active episodes, actions by kind, errors, policy batch sizes.
//! Recorded here and only here: the transports call [`Metrics::record_request`], the service
//! [`Metrics::record_decision`] and [`Metrics::set_active_episodes`]; per named client,
//! [`Metrics::record_client_request`] and [`Metrics::set_client_episodes`].

use prometheus::{Encoder, Histogram, HistogramOpts, HistogramVec, IntCounterVec, IntGauge, IntGaugeVec, Opts, Registry, TextEncoder};

pub struct Metrics {
    registry: Registry,
    requests: IntCounterVec,
    request_seconds: HistogramVec,
    decision_seconds: Histogram,
    active_episodes: IntGauge,
    actions: IntCounterVec,
    errors: IntCounterVec,
    /// Per named client (`--api-keys`: a bounded set of labels).
    client_requests: IntCounterVec,
    client_episodes: IntGaugeVec,
}

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

impl Metrics {
    pub fn new() -> Metrics {
        let registry = Registry::new();
        let buckets = vec![0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0];
        let requests =
            IntCounterVec::new(Opts::new("gridagent_requests_total", "Requests by route and status"), &["route", "status"]).unwrap();
        let request_seconds = HistogramVec::new(
            HistogramOpts::new("gridagent_request_duration_seconds", "Request latency by route").buckets(buckets.clone()),
            &["route"],
        )
        .unwrap();
        let decision_seconds =
            Histogram::with_opts(HistogramOpts::new("gridagent_decision_duration_seconds", "Time of one agent decision").buckets(buckets))
                .unwrap();
        let active_episodes = IntGauge::new("gridagent_active_episodes", "Episodes held by the server").unwrap();
        let actions = IntCounterVec::new(Opts::new("gridagent_actions_total", "Decisions by kind"), &["kind"]).unwrap();
        let errors = IntCounterVec::new(
            Opts::new("gridagent_errors_total", "Failed requests by status (HTTP status, or gRPC code number)"),
            &["kind"],
        )
        .unwrap();
        let client_requests = IntCounterVec::new(
            Opts::new("gridagent_client_requests_total", "Requests by named client (--api-keys) and status"),
            &["client", "status"],
        )
        .unwrap();
        let client_episodes =
            IntGaugeVec::new(Opts::new("gridagent_client_episodes", "Episodes held by named client (--api-keys)"), &["client"]).unwrap();
        for c in [
            Box::new(requests.clone()) as Box<dyn prometheus::core::Collector>,
            Box::new(request_seconds.clone()),
            Box::new(decision_seconds.clone()),
            Box::new(active_episodes.clone()),
            Box::new(actions.clone()),
            Box::new(errors.clone()),
            Box::new(client_requests.clone()),
            Box::new(client_episodes.clone()),
        ] {
            registry.register(c).unwrap();
        }
        Metrics {
            registry,
            requests,
            request_seconds,
            decision_seconds,
            active_episodes,
            actions,
            errors,
            client_requests,
            client_episodes,
        }
    }

    /// `gridagent_policy_batch_size` of one model (the model's entry in the service holds it
    /// and the service registers it with [`Metrics::register_model`]).
    pub fn policy_batch_sizes(model: &str) -> prometheus::Result<Histogram> {
        let opts = HistogramOpts::new("gridagent_policy_batch_size", "Goal requests per policy call").const_label("model", model);
        Histogram::with_opts(opts.buckets(vec![1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0]))
    }

    /// A model's own series (its policy batch sizes). A second model of the same name is not
    /// registered (a warning is logged) and its batch sizes are not exported.
    pub fn register_model(&self, model: &str, batch_sizes: &Histogram) {
        if let Err(e) = self.registry.register(Box::new(batch_sizes.clone())) {
            tracing::warn!(model = %model, "policy batch-size metric not registered: {e}");
        }
    }

    /// One request of `route` (an HTTP route, `grpc Act`, `grpc RunEpisode` per message)
    /// answered with `status` (HTTP status, or gRPC code number; `failed` counts it as an error).
    pub fn record_request(&self, route: &str, status: &str, failed: bool, elapsed: std::time::Duration) {
        self.requests.with_label_values(&[route, status]).inc();
        self.request_seconds.with_label_values(&[route]).observe(elapsed.as_secs_f64());
        if failed {
            self.errors.with_label_values(&[status]).inc();
        }
    }

    /// One decision of kind `kind` that took `elapsed`.
    pub fn record_decision(&self, kind: &str, elapsed: std::time::Duration) {
        self.decision_seconds.observe(elapsed.as_secs_f64());
        self.actions.with_label_values(&[kind]).inc();
    }

    /// A request of a named client answered with `status`.
    pub fn record_client_request(&self, client: &str, status: &str) {
        self.client_requests.with_label_values(&[client, status]).inc();
    }

    pub fn set_client_episodes(&self, client: &str, n: usize) {
        self.client_episodes.with_label_values(&[client]).set(n as i64);
    }

    pub fn set_active_episodes(&self, n: usize) {
        self.active_episodes.set(n as i64);
    }

    /// The text exposition format.
    pub fn render(&self) -> String {
        let mut buf = Vec::new();
        TextEncoder::new().encode(&self.registry.gather(), &mut buf).unwrap_or_default();
        String::from_utf8(buf).unwrap_or_default()
    }
}
