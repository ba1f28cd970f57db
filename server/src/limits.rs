//! One set of limits for both transports: decisions in flight (a semaphore shared by HTTP and
//! gRPC; the others wait), the time a decision may take (waiting included), the body size and
//! the time to receive a body; the connection rules; and the optional API key.

use std::sync::Arc;
use std::time::Duration;

use tokio::sync::Semaphore;

use crate::service::ServiceError;
use crate::tenants::{client_of, Client, Keys, Tenant};

/// The limits of both front ends.
#[derive(Debug, Clone, Copy)]
pub struct HttpLimits {
    /// A decision (waiting for a permit included) that takes longer fails: 408 / DEADLINE_EXCEEDED.
    pub request_timeout: Duration,
    /// Largest HTTP body and gRPC message.
    pub body_limit: usize,
    /// Decisions in flight at once, HTTP and gRPC together.
    pub concurrency: usize,
    /// An HTTP body must arrive within this, before it may wait for a decision permit.
    pub body_timeout: Duration,
    /// An HTTP request head (and a TLS handshake) must arrive within this; the connection is
    /// closed otherwise.
    pub header_timeout: Duration,
    /// Connections open at once, per transport. HTTP closes further ones as they arrive; gRPC
    /// first closes its longest idle connection (no call open) to make room.
    pub max_connections: usize,
    /// gRPC: streams open at once on one connection (HTTP/2 SETTINGS_MAX_CONCURRENT_STREAMS).
    pub max_streams: u32,
    /// gRPC: a connection with no call open for this long is closed.
    pub idle_timeout: Duration,
    /// gRPC: an HTTP/2 ping after this long without traffic; no answer within it closes the connection.
    pub keepalive: Duration,
    /// gRPC: bytes of messages begun but not complete, per connection and over all connections.
    pub unfinished_per_connection: usize,
    pub unfinished_total: usize,
}

impl Default for HttpLimits {
    fn default() -> Self {
        HttpLimits {
            request_timeout: Duration::from_secs(10),
            body_limit: 4 << 20,
            concurrency: 64,
            body_timeout: Duration::from_secs(5),
            header_timeout: Duration::from_secs(5),
            max_connections: 1024,
            max_streams: 100,
            idle_timeout: Duration::from_secs(120),
            keepalive: Duration::from_secs(30),
            unfinished_per_connection: 8 << 20,
            unfinished_total: 64 << 20,
        }
    }
}

/// What the front ends share at run time.
#[derive(Clone)]
pub struct Gate {
    pub limits: HttpLimits,
    permits: Arc<Semaphore>,
    /// `Authorization: Bearer <key>` (HTTP) / `authorization` metadata (gRPC) required unless open.
    pub keys: Arc<Keys>,
    /// Without named keys, a client's address is the last hop of `X-Forwarded-For` (a proxy in
    /// front appends it) rather than the peer's.
    pub trust_forwarded_for: bool,
}

impl Gate {
    pub fn new(limits: HttpLimits, keys: Keys, trust_forwarded_for: bool) -> Gate {
        Gate { limits, permits: Arc::new(Semaphore::new(limits.concurrency.max(1))), keys: Arc::new(keys), trust_forwarded_for }
    }

    /// Run a CPU-bound decision on the blocking pool once a permit is free, within the
    /// request timeout. The permit goes with the work: a decision that outlives its
    /// request still counts until it ends.
    pub async fn decide<T: Send + 'static>(
        &self,
        work: impl FnOnce() -> Result<T, ServiceError> + Send + 'static,
    ) -> Result<T, ServiceError> {
        let permits = self.permits.clone();
        let run = async move {
            let permit = permits.acquire_owned().await.map_err(|_| ServiceError::ShuttingDown)?;
            tokio::task::spawn_blocking(move || {
                let _permit = permit;
                work()
            })
            .await
            .map_err(|e| {
                tracing::error!("decision task failed: {e}");
                ServiceError::Internal
            })?
        };
        tokio::time::timeout(self.limits.request_timeout, run).await.map_err(|_| ServiceError::Timeout(self.limits.request_timeout))?
    }

    /// Who `header` (the value of `Authorization`) authenticates; None when it is refused.
    pub fn authorize(&self, header: Option<&str>) -> Option<Tenant> {
        self.keys.authorize(header)
    }

    /// The client of a request that `authorize` let through.
    pub fn client(&self, tenant: Option<&Tenant>, peer: Option<std::net::SocketAddr>, forwarded_for: Option<&str>) -> Client {
        client_of(tenant, peer, forwarded_for, self.trust_forwarded_for)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_key_is_checked_exactly() {
        let open = Gate::new(HttpLimits::default(), Keys::Open, false);
        assert!(open.authorize(None).is_some());
        let g = Gate::new(HttpLimits::default(), Keys::Shared("s3cret".into()), false);
        assert!(g.authorize(Some("Bearer s3cret")).is_some());
        for h in [None, Some("s3cret"), Some("Bearer s3cre"), Some("Bearer s3cret "), Some("bearer s3cret"), Some("Bearer S3cret")] {
            assert!(g.authorize(h).is_none(), "{h:?}");
        }
    }

    #[tokio::test]
    async fn decisions_wait_for_a_permit_and_time_out() {
        let g = Gate::new(
            HttpLimits { concurrency: 1, request_timeout: Duration::from_millis(200), ..HttpLimits::default() },
            Keys::Open,
            false,
        );
        let slow = g.clone();
        let first = tokio::spawn(async move {
            slow.decide(|| {
                std::thread::sleep(Duration::from_millis(600));
                Ok(1)
            })
            .await
        });
        tokio::time::sleep(Duration::from_millis(50)).await;
        // the only permit is taken: this one waits, then times out
        let second = g.decide(|| Ok(2)).await;
        assert!(matches!(second, Err(ServiceError::Timeout(_))), "{:?}", second.err());
        assert!(matches!(first.await.unwrap(), Err(ServiceError::Timeout(_))));
    }
}
