"""The client's HTTP: one kept-alive connection to the server (http.client, no dependency),
timeouts, a bounded retry with back-off while the server answers 503 (it is draining or
not ready), and the server's JSON error raised as a typed ServerError."""
import http.client
import json
import time
import urllib.parse


class ServerError(RuntimeError):
    """The server refused a request: its HTTP status, its error kind and message (the
    server's JSON `{"error", "kind"}`), and the path asked."""

    def __init__(self, path, status, kind, message):
        super().__init__(f"{path}: {status} {kind}: {message}")
        self.path, self.status, self.kind, self.message = path, status, kind, message


class Connection:
    """Requests to one server over one kept-alive connection (re-opened when the server has
    closed it). A 503 is retried `retries` times, waiting `backoff` seconds, then twice that,
    and so on; any other error status raises ServerError at once."""

    def __init__(self, url, timeout=30.0, retries=4, backoff=0.25, api_key=None):
        u = urllib.parse.urlsplit(url)
        if u.scheme not in ("http", "https") or not u.hostname:
            raise ValueError(f"{url!r}: expected http://host:port or https://host:port")
        self.scheme, self.host, self.port = u.scheme, u.hostname, u.port
        self.base = u.path.rstrip("/")
        self.timeout, self.retries, self.backoff, self.api_key = timeout, retries, backoff, api_key
        self._conn = None
        self.opened = 0  # connections opened so far (one, while the server keeps it alive)

    def _connection(self):
        if self._conn is None:
            cls = http.client.HTTPSConnection if self.scheme == "https" else http.client.HTTPConnection
            self._conn = cls(self.host, self.port, timeout=self.timeout)
            self.opened += 1
        return self._conn

    def close(self):
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def _once(self, method, path, body):
        headers = {"Content-Type": "application/json"} if body is not None else {}
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        data = None if body is None else json.dumps(body).encode()
        for attempt in range(2):
            conn, fresh = self._connection(), self._conn.sock is None
            try:
                conn.request(method, self.base + path, body=data, headers=headers)
                r = conn.getresponse()
                return r.status, r.read(), r.getheader("Connection", "").lower() == "close"
            except (http.client.RemoteDisconnected, ConnectionResetError, BrokenPipeError):
                # a kept-alive connection the server closed meanwhile: once more on a new one
                self.close()
                if fresh or attempt == 1:
                    raise
        raise AssertionError("unreachable")

    def request(self, method, path, body=None):
        """The decoded JSON answer (None for an empty one), or ServerError."""
        wait = self.backoff
        for attempt in range(self.retries + 1):
            status, raw, closing = self._once(method, path, body)
            if closing:
                self.close()
            if status == 503 and attempt < self.retries:
                time.sleep(wait)
                wait *= 2
                continue
            if status >= 400:
                try:
                    err = json.loads(raw)
                    kind, message = err.get("kind", "error"), err.get("error", "")
                except (ValueError, AttributeError):
                    kind, message = "error", raw.decode(errors="replace")[:200]
                raise ServerError(path, status, kind, message)
            return json.loads(raw) if raw else None
        raise AssertionError("unreachable")
