//! How gRPC connections are taken in, with the HTTP front end's rules: a TLS handshake and the
//! HTTP/2 preface within the header deadline, a cap on open connections that closes an idle one
//! (no stream open) before it refuses a newcomer, an idle timeout, and a bound on the bytes of
//! unfinished messages per connection and in total, with a deadline for a message to complete.
//! tonic's own accept loop has none of these: it waits for a silent socket forever.

use std::collections::HashMap;
use std::future::Future;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};

use bytes::{Buf, Bytes};
use http_body::Frame;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio_rustls::TlsAcceptor;
use tokio_util::sync::{CancellationToken, WaitForCancellationFutureOwned};
use tonic::body::Body;
use tonic::transport::server::{Connected, TcpConnectInfo};
use tonic::Status;

use crate::limits::HttpLimits;
use crate::listen::{accept, Io};

/// What every HTTP/2 connection starts with (RFC 9113 §3.4).
const PREFACE: &[u8; 24] = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n";

/// One open gRPC connection.
struct Conn {
    id: u64,
    local: Option<SocketAddr>,
    peer: SocketAddr,
    /// Calls (streams) in progress.
    active: AtomicUsize,
    /// Since when no call is in progress (the accept time before the first).
    idle_since: Mutex<Instant>,
    /// Bytes of messages received but not yet complete, over all its streams.
    unfinished: AtomicUsize,
    close: CancellationToken,
}

impl Conn {
    fn idle_for(&self) -> Option<Duration> {
        (self.active.load(Ordering::Acquire) == 0).then(|| self.idle_since.lock().expect("idle_since").elapsed())
    }
}

/// The open connections of the gRPC port and the unfinished bytes of them all.
pub struct Connections {
    limits: HttpLimits,
    open: Mutex<HashMap<SocketAddr, Arc<Conn>>>,
    next_id: AtomicU64,
    unfinished: AtomicUsize,
}

impl Connections {
    pub fn new(limits: HttpLimits) -> Arc<Connections> {
        Arc::new(Connections { limits, open: Mutex::new(HashMap::new()), next_id: AtomicU64::new(0), unfinished: AtomicUsize::new(0) })
    }

    pub fn open_count(&self) -> usize {
        self.open.lock().expect("connections").len()
    }

    pub fn unfinished_bytes(&self) -> usize {
        self.unfinished.load(Ordering::Acquire)
    }

    /// A place for a new connection: when the cap is reached, the connection idle the longest
    /// is closed to make room; with every connection busy, None.
    fn admit(&self, local: Option<SocketAddr>, peer: SocketAddr) -> Option<Arc<Conn>> {
        let mut open = self.open.lock().expect("connections");
        if open.len() >= self.limits.max_connections.max(1) {
            let victim = open.values().filter_map(|c| c.idle_for().map(|d| (d, c.peer))).max_by_key(|(d, _)| *d).map(|(_, p)| p)?;
            if let Some(c) = open.remove(&victim) {
                tracing::debug!(peer = %c.peer, "gRPC connection cap reached: the longest idle connection is closed");
                c.close.cancel();
            }
        }
        let conn = Arc::new(Conn {
            id: self.next_id.fetch_add(1, Ordering::Relaxed),
            local,
            peer,
            active: AtomicUsize::new(0),
            idle_since: Mutex::new(Instant::now()),
            unfinished: AtomicUsize::new(0),
            close: CancellationToken::new(),
        });
        open.insert(peer, conn.clone());
        Some(conn)
    }

    fn remove(&self, conn: &Conn) {
        let mut open = self.open.lock().expect("connections");
        if open.get(&conn.peer).is_some_and(|c| c.id == conn.id) {
            open.remove(&conn.peer);
        }
    }

    fn get(&self, peer: SocketAddr) -> Option<Arc<Conn>> {
        self.open.lock().expect("connections").get(&peer).cloned()
    }

    /// Close the connections idle for longer than the idle timeout.
    fn close_idle(&self) -> usize {
        let limit = self.limits.idle_timeout;
        let mut open = self.open.lock().expect("connections");
        let idle: Vec<SocketAddr> = open.values().filter(|c| c.idle_for().is_some_and(|d| d >= limit)).map(|c| c.peer).collect();
        for p in &idle {
            if let Some(c) = open.remove(p) {
                c.close.cancel();
            }
        }
        idle.len()
    }

    /// Take `n` more unfinished bytes for `conn`, within both bounds.
    fn reserve(&self, conn: &Conn, n: usize) -> Result<(), Status> {
        let l = &self.limits;
        if conn.unfinished.fetch_add(n, Ordering::AcqRel) + n > l.unfinished_per_connection {
            conn.unfinished.fetch_sub(n, Ordering::AcqRel);
            return Err(Status::resource_exhausted(format!(
                "more than {} bytes of unfinished messages on this connection",
                l.unfinished_per_connection
            )));
        }
        if self.unfinished.fetch_add(n, Ordering::AcqRel) + n > l.unfinished_total {
            self.unfinished.fetch_sub(n, Ordering::AcqRel);
            conn.unfinished.fetch_sub(n, Ordering::AcqRel);
            return Err(Status::resource_exhausted("the server holds too many unfinished messages; try again"));
        }
        Ok(())
    }

    fn release(&self, conn: &Conn, n: usize) {
        conn.unfinished.fetch_sub(n, Ordering::AcqRel);
        self.unfinished.fetch_sub(n, Ordering::AcqRel);
    }
}

/// TLS (when configured) and the HTTP/2 preface, both before the header deadline; the preface
/// read here is given back to tonic first.
async fn handshake(
    tcp: TcpStream,
    tls: Option<TlsAcceptor>,
    deadline: tokio::time::Instant,
) -> Result<(Box<dyn Io>, [u8; 24]), &'static str> {
    let mut io: Box<dyn Io> = match tls {
        None => Box::new(tcp),
        Some(acceptor) => match tokio::time::timeout_at(deadline, acceptor.accept(tcp)).await {
            Ok(Ok(s)) => Box::new(s),
            Ok(Err(_)) => return Err("TLS handshake failed"),
            Err(_) => return Err("TLS handshake timed out"),
        },
    };
    let mut preface = [0u8; 24];
    match tokio::time::timeout_at(deadline, io.read_exact(&mut preface)).await {
        Ok(Ok(_)) if &preface == PREFACE => Ok((io, preface)),
        Ok(Ok(_)) => Err("not HTTP/2 (no connection preface)"),
        Ok(Err(_)) => Err("closed before the HTTP/2 preface"),
        Err(_) => Err("no HTTP/2 preface within the header deadline"),
    }
}

/// The gRPC port's connections, as tonic's `serve_with_incoming` takes them, and their registry
/// (for [`Tracking`]). The accept loop ends when the server drops the stream.
pub fn incoming(
    listener: TcpListener,
    limits: HttpLimits,
    tls: Option<TlsAcceptor>,
) -> (impl tokio_stream::Stream<Item = std::io::Result<GrpcIo>>, Arc<Connections>) {
    let conns = Connections::new(limits);
    let (tx, rx) = tokio::sync::mpsc::channel::<std::io::Result<GrpcIo>>(16);
    let registry = conns.clone();
    tokio::spawn(async move {
        let local = listener.local_addr().ok();
        let period = (limits.idle_timeout / 4).clamp(Duration::from_millis(50), Duration::from_secs(1));
        let mut sweep = tokio::time::interval(period);
        loop {
            let (tcp, peer) = tokio::select! {
                c = accept(&listener) => c,
                _ = sweep.tick() => {
                    let n = registry.close_idle();
                    if n > 0 {
                        tracing::debug!(closed = n, "idle gRPC connections closed");
                    }
                    continue;
                }
                _ = tx.closed() => break,
            };
            let Some(conn) = registry.admit(local, peer) else {
                tracing::debug!(%peer, "gRPC connection cap reached, every connection busy: connection closed");
                continue;
            };
            let _ = tcp.set_nodelay(true);
            let (tx, tls, registry) = (tx.clone(), tls.clone(), registry.clone());
            tokio::spawn(async move {
                let deadline = tokio::time::Instant::now() + limits.header_timeout;
                let shaken = tokio::select! {
                    r = handshake(tcp, tls, deadline) => r,
                    _ = conn.close.cancelled() => Err("closed for a newer connection"),
                };
                match shaken {
                    Ok((io, preface)) => {
                        let closed = conn.close.clone().cancelled_owned();
                        let io = GrpcIo { io, preface: Bytes::copy_from_slice(&preface), conn, registry, closed: Box::pin(closed) };
                        let _ = tx.send(Ok(io)).await;
                    }
                    Err(why) => {
                        tracing::debug!(%peer, why, "gRPC connection closed");
                        registry.remove(&conn);
                    }
                }
            });
        }
    });
    (tokio_stream::wrappers::ReceiverStream::new(rx), conns)
}

/// A gRPC connection as tonic serves it: the preface read at the handshake comes first; it
/// ends (an error on the next read or write) when the registry closes it.
pub struct GrpcIo {
    io: Box<dyn Io>,
    preface: Bytes,
    conn: Arc<Conn>,
    registry: Arc<Connections>,
    closed: Pin<Box<WaitForCancellationFutureOwned>>,
}

impl GrpcIo {
    fn closed(&mut self, cx: &mut Context<'_>) -> bool {
        self.closed.as_mut().poll(cx).is_ready()
    }
}

fn aborted() -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::ConnectionAborted, "connection closed by the server (idle, or the cap)")
}

impl Drop for GrpcIo {
    fn drop(&mut self) {
        self.registry.remove(&self.conn);
    }
}

impl Connected for GrpcIo {
    type ConnectInfo = TcpConnectInfo;
    fn connect_info(&self) -> TcpConnectInfo {
        TcpConnectInfo { local_addr: self.conn.local, remote_addr: Some(self.conn.peer) }
    }
}

impl AsyncRead for GrpcIo {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<std::io::Result<()>> {
        if self.closed(cx) {
            return Poll::Ready(Err(aborted()));
        }
        if !self.preface.is_empty() {
            let n = self.preface.len().min(buf.remaining());
            buf.put_slice(&self.preface[..n]);
            self.preface.advance(n);
            return Poll::Ready(Ok(()));
        }
        Pin::new(&mut self.io).poll_read(cx, buf)
    }
}

impl AsyncWrite for GrpcIo {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<std::io::Result<usize>> {
        if self.closed(cx) {
            return Poll::Ready(Err(aborted()));
        }
        Pin::new(&mut self.io).poll_write(cx, buf)
    }
    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.io).poll_flush(cx)
    }
    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.io).poll_shutdown(cx)
    }
    fn poll_write_vectored(mut self: Pin<&mut Self>, cx: &mut Context<'_>, bufs: &[std::io::IoSlice<'_>]) -> Poll<std::io::Result<usize>> {
        if self.closed(cx) {
            return Poll::Ready(Err(aborted()));
        }
        Pin::new(&mut self.io).poll_write_vectored(cx, bufs)
    }
    fn is_write_vectored(&self) -> bool {
        self.io.is_write_vectored()
    }
}

/// A call in progress on a connection: the connection is not idle until it ends.
struct Active(Arc<Conn>);

impl Active {
    fn new(conn: Arc<Conn>) -> Active {
        conn.active.fetch_add(1, Ordering::AcqRel);
        Active(conn)
    }
}

impl Drop for Active {
    fn drop(&mut self) {
        if self.0.active.fetch_sub(1, Ordering::AcqRel) == 1 {
            *self.0.idle_since.lock().expect("idle_since") = Instant::now();
        }
    }
}

/// The tower layer that ties each call to its connection: counted as active while its
/// response is being sent, its request body read under the unfinished-bytes bounds and the
/// body deadline.
#[derive(Clone)]
pub struct Tracking(pub Arc<Connections>);

impl<S> tower::Layer<S> for Tracking {
    type Service = Tracked<S>;
    fn layer(&self, inner: S) -> Tracked<S> {
        Tracked { inner, conns: self.0.clone() }
    }
}

#[derive(Clone)]
pub struct Tracked<S> {
    inner: S,
    conns: Arc<Connections>,
}

type BoxFuture<T> = Pin<Box<dyn Future<Output = T> + Send>>;

impl<S> tower::Service<http::Request<Body>> for Tracked<S>
where
    S: tower::Service<http::Request<Body>, Response = http::Response<Body>> + Send,
    S::Future: Send + 'static,
{
    type Response = http::Response<Body>;
    type Error = S::Error;
    type Future = BoxFuture<Result<http::Response<Body>, S::Error>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), S::Error>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, req: http::Request<Body>) -> Self::Future {
        let peer = req.extensions().get::<TcpConnectInfo>().and_then(|i| i.remote_addr);
        let Some(conn) = peer.and_then(|p| self.conns.get(p)) else {
            return Box::pin(self.inner.call(req));
        };
        let active = Active::new(conn.clone());
        let compressed_ok = req.headers().contains_key("grpc-encoding");
        let (parts, body) = req.into_parts();
        let body = Body::new(Bounded {
            inner: body,
            conn,
            conns: self.conns.clone(),
            framing: Framing::default(),
            held: 0,
            compressed_ok,
            deadline: None,
        });
        let fut = self.inner.call(http::Request::from_parts(parts, body));
        Box::pin(async move {
            let res = fut.await?;
            let (parts, body) = res.into_parts();
            Ok(http::Response::from_parts(parts, Body::new(Held { inner: body, _active: active })))
        })
    }
}

/// A response body that keeps its call counted as active until it is sent or dropped.
struct Held {
    inner: Body,
    _active: Active,
}

impl http_body::Body for Held {
    type Data = Bytes;
    type Error = Status;
    fn poll_frame(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Result<Frame<Bytes>, Status>>> {
        Pin::new(&mut self.inner).poll_frame(cx)
    }
    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }
    fn size_hint(&self) -> http_body::SizeHint {
        self.inner.size_hint()
    }
}

/// Where a request body is in gRPC's length-prefixed framing (a flag byte and a 4-byte length,
/// then the message).
#[derive(Default, Debug, PartialEq)]
struct Framing {
    header: [u8; 5],
    header_len: usize,
    /// Message bytes still to come, once the header is complete.
    remaining: usize,
    /// Bytes of the current message so far (header included); 0 between messages.
    current: usize,
    /// A header's flag byte that is neither 0 nor, with an encoding declared, 1 (compressed).
    bad_flag: Option<u8>,
    /// Messages completed so far.
    completed: u64,
}

impl Framing {
    /// Read `data`; returns the bytes of the message left unfinished at its end.
    #[cfg(test)]
    fn feed(&mut self, data: &[u8]) -> usize {
        self.feed_with(data, true)
    }

    /// [`Framing::feed`], with whether the call declared a `grpc-encoding` (compressed
    /// messages allowed).
    fn feed_with(&mut self, mut data: &[u8], compressed_ok: bool) -> usize {
        while !data.is_empty() {
            if self.header_len < 5 {
                let n = (5 - self.header_len).min(data.len());
                self.header[self.header_len..self.header_len + n].copy_from_slice(&data[..n]);
                self.header_len += n;
                self.current += n;
                data = &data[n..];
                if self.header_len == 5 {
                    self.remaining = u32::from_be_bytes([self.header[1], self.header[2], self.header[3], self.header[4]]) as usize;
                    let flag = self.header[0];
                    if flag > 1 || (flag == 1 && !compressed_ok) {
                        self.bad_flag = self.bad_flag.or(Some(flag));
                    }
                }
            } else {
                let n = self.remaining.min(data.len());
                self.remaining -= n;
                self.current += n;
                data = &data[n..];
            }
            if self.header_len == 5 && self.remaining == 0 {
                *self = Framing { bad_flag: self.bad_flag, completed: self.completed + 1, ..Framing::default() };
            }
        }
        self.current
    }
}

/// A request body read under the bounds: the bytes of its unfinished message are reserved in
/// the registry, and a message must complete within the body deadline once it has begun.
struct Bounded {
    inner: Body,
    conn: Arc<Conn>,
    conns: Arc<Connections>,
    framing: Framing,
    /// Bytes reserved for the unfinished message.
    held: usize,
    /// The call declared a `grpc-encoding`.
    compressed_ok: bool,
    deadline: Option<Pin<Box<tokio::time::Sleep>>>,
}

impl Bounded {
    fn account(&mut self, data: &Bytes) -> Result<(), Status> {
        let completed = self.framing.completed;
        let now = self.framing.feed_with(data, self.compressed_ok);
        if let Some(flag) = self.framing.bad_flag {
            let why = if flag == 1 {
                "a compressed message, but the call declares no grpc-encoding".to_string()
            } else {
                format!("a message flag of {flag} (0: plain, 1: compressed)")
            };
            return Err(Status::invalid_argument(why));
        }
        if now > self.held {
            self.conns.reserve(&self.conn, now - self.held)?;
        } else {
            self.conns.release(&self.conn, self.held - now);
        }
        if now == 0 {
            self.deadline = None;
        } else if self.held == 0 || self.framing.completed != completed || self.deadline.is_none() {
            // a message began in this frame (perhaps after the end of another): its own deadline
            self.deadline = Some(Box::pin(tokio::time::sleep(self.conns.limits.body_timeout)));
        }
        self.held = now;
        Ok(())
    }
}

impl Drop for Bounded {
    fn drop(&mut self) {
        self.conns.release(&self.conn, self.held);
    }
}

impl http_body::Body for Bounded {
    type Data = Bytes;
    type Error = Status;
    fn poll_frame(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Result<Frame<Bytes>, Status>>> {
        match Pin::new(&mut self.inner).poll_frame(cx) {
            Poll::Ready(Some(Ok(frame))) => {
                if let Some(data) = frame.data_ref() {
                    let data = data.clone();
                    if let Err(st) = self.account(&data) {
                        return Poll::Ready(Some(Err(st)));
                    }
                }
                Poll::Ready(Some(Ok(frame)))
            }
            Poll::Pending => {
                let timeout = self.conns.limits.body_timeout;
                if let Some(d) = self.deadline.as_mut() {
                    if d.as_mut().poll(cx).is_ready() {
                        self.deadline = None;
                        return Poll::Ready(Some(Err(Status::deadline_exceeded(format!("a message did not complete within {timeout:?}")))));
                    }
                }
                Poll::Pending
            }
            // the client ended its side inside a message: its error, not the server's (tonic
            // would answer INTERNAL, "Unexpected EOF decoding stream")
            Poll::Ready(None) if self.framing.current > 0 => {
                let (got, left) = (self.framing.current, self.framing.remaining);
                self.framing = Framing::default();
                Poll::Ready(Some(Err(Status::invalid_argument(format!(
                    "the request ended inside a message ({got} bytes received, {left} more announced)"
                )))))
            }
            other => other,
        }
    }
    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }
    fn size_hint(&self) -> http_body::SizeHint {
        self.inner.size_hint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(len: u32) -> Vec<u8> {
        let mut v = vec![0u8];
        v.extend_from_slice(&len.to_be_bytes());
        v.extend(std::iter::repeat_n(7u8, len as usize));
        v
    }

    #[test]
    fn framing_counts_the_unfinished_message_across_chunks() {
        let mut f = Framing::default();
        let two = [frame(10), frame(3)].concat();
        assert_eq!(f.feed(&two), 0, "two whole messages leave nothing unfinished");
        let big = frame(100);
        assert_eq!(f.feed(&big[..2]), 2, "a split header");
        assert_eq!(f.feed(&big[2..50]), 50);
        assert_eq!(f.feed(&[&big[50..], &frame(4)[..3]].concat()), 3, "the end of one and the start of the next");
        assert_eq!(f.feed(&frame(4)[3..]), 0);
        assert_eq!(f.feed(&frame(0)), 0, "an empty message is complete at its header");
        assert_eq!(f, Framing { completed: 5, ..Framing::default() }, "between messages, five of them complete");
        let mut f = Framing::default();
        assert_eq!(f.feed_with(&[1, 0, 0, 0, 1, 9], false), 0);
        assert_eq!(f.bad_flag, Some(1), "compressed without an encoding");
        let mut f = Framing::default();
        f.feed_with(&[1, 0, 0, 0, 1, 9], true);
        assert_eq!(f.bad_flag, None);
        f.feed_with(&[7, 0, 0, 0, 0], true);
        assert_eq!(f.bad_flag, Some(7));
    }

    fn limits(per_conn: usize, total: usize, max_connections: usize) -> HttpLimits {
        HttpLimits { unfinished_per_connection: per_conn, unfinished_total: total, max_connections, ..HttpLimits::default() }
    }

    #[test]
    fn reservations_respect_both_bounds_and_are_given_back() {
        let conns = Connections::new(limits(100, 150, 8));
        let a = conns.admit(None, "127.0.0.1:1".parse().unwrap()).unwrap();
        let b = conns.admit(None, "127.0.0.1:2".parse().unwrap()).unwrap();
        conns.reserve(&a, 100).unwrap();
        assert_eq!(conns.reserve(&a, 1).unwrap_err().code(), tonic::Code::ResourceExhausted, "per connection");
        conns.reserve(&b, 50).unwrap();
        assert_eq!(conns.reserve(&b, 1).unwrap_err().code(), tonic::Code::ResourceExhausted, "in total");
        assert_eq!(conns.unfinished_bytes(), 150);
        conns.release(&a, 100);
        conns.reserve(&b, 50).unwrap();
        assert_eq!((a.unfinished.load(Ordering::Acquire), b.unfinished.load(Ordering::Acquire), conns.unfinished_bytes()), (0, 100, 100));
    }

    #[test]
    fn the_cap_closes_the_longest_idle_connection_and_never_a_busy_one() {
        let conns = Connections::new(limits(100, 100, 2));
        let old = conns.admit(None, "127.0.0.1:1".parse().unwrap()).unwrap();
        std::thread::sleep(Duration::from_millis(5));
        let busy = conns.admit(None, "127.0.0.1:2".parse().unwrap()).unwrap();
        let _call = Active::new(busy.clone());
        let new = conns.admit(None, "127.0.0.1:3".parse().unwrap()).unwrap();
        assert!(old.close.is_cancelled() && !busy.close.is_cancelled() && !new.close.is_cancelled());
        let _call2 = Active::new(new.clone());
        assert!(conns.admit(None, "127.0.0.1:4".parse().unwrap()).is_none(), "every connection busy: the newcomer is refused");
        assert_eq!(conns.open_count(), 2);
        // a removed connection's late drop does not remove a newer one on the same address
        conns.remove(&old);
        assert_eq!(conns.open_count(), 2);
    }
}
