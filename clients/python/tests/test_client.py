"""The client's HTTP against a real grid-agent server on loopback (target/debug/grid-agent, or
$GRIDAGENT_BIN): one kept-alive connection for a whole episode of real Grid2Op, a new one when
the server has closed it, the server's JSON errors as typed ServerErrors. The 503 back-off is
checked against a local server that answers 503 on purpose (the real one only does while it
drains)."""
import http.server
import os
import pathlib
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import warnings

ROOT = pathlib.Path(__file__).resolve().parents[3]
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
warnings.filterwarnings("ignore")
import grid2op  # noqa: E402
from gridagent_client import Connection, GridAgentClient, ServerError  # noqa: E402
from lightsim2grid import LightSimBackend  # noqa: E402

CASE5 = ROOT / "data" / "rte_case5_example"
MODEL = ROOT / "agent" / "tests" / "fixtures" / "test_policy_rte_case5_example"


class Server:
    """grid-agent serve on free loopback ports."""

    def __init__(self, *flags):
        binary = os.environ.get("GRIDAGENT_BIN") or str(ROOT / "target" / "debug" / "grid-agent")
        if not os.path.exists(binary):
            raise RuntimeError(f"{binary}: build it first (cargo build -p server), or set GRIDAGENT_BIN")
        self.dir = tempfile.TemporaryDirectory()
        out = os.path.join(self.dir.name, "out")
        with open(out, "w") as stdout:
            self.proc = subprocess.Popen([binary, "serve", "--model", str(MODEL), "--data-dir", str(ROOT / "data"), "--http",
                                          "127.0.0.1:0", "--grpc", "127.0.0.1:0", *flags], stdout=stdout, stderr=subprocess.DEVNULL, cwd=ROOT)
        for _ in range(300):
            text = pathlib.Path(out).read_text()
            if "HTTP on" in text:
                self.url = text.split("HTTP on ")[1].split(",")[0]
                return
            time.sleep(0.1)
        self.proc.kill()
        raise RuntimeError("the server did not start")

    def stop(self):
        self.proc.terminate()
        self.proc.wait(timeout=30)
        self.dir.cleanup()


class AgainstARealServer(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.key_dir = tempfile.TemporaryDirectory()
        key_file = os.path.join(cls.key_dir.name, "api.key")
        pathlib.Path(key_file).write_text("client-test-key-0123\n")
        cls.server = Server("--api-key-file", key_file, "--header-timeout", "1s")

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()
        cls.key_dir.cleanup()

    def test_an_episode_goes_over_one_kept_alive_connection(self):
        env = grid2op.make(str(CASE5), backend=LightSimBackend())
        agent = GridAgentClient(env.action_space, self.server.url, api_key="client-test-key-0123")
        obs, reward, done = env.reset(), 0.0, False
        for _ in range(20):
            obs, reward, done, _ = env.step(agent.act(obs, reward, done))
            if done:
                break
        self.assertEqual(agent.http.opened, 1, "one connection for the episode's 21 requests")
        agent.close()
        env.close()

    def test_a_connection_the_server_closed_is_opened_again(self):
        c = Connection(self.server.url, api_key="client-test-key-0123")
        self.addCleanup(c.close)
        self.assertIn("models", c.request("GET", "/v1/models"))
        time.sleep(2.5)  # past the server's 1 s header deadline: it closes the idle connection
        self.assertIn("models", c.request("GET", "/v1/models"))
        self.assertLessEqual(c.opened, 2)

    def test_the_servers_errors_are_typed(self):
        c = Connection(self.server.url, api_key="client-test-key-0123")
        self.addCleanup(c.close)
        with self.assertRaises(ServerError) as e:
            c.request("POST", "/act", {"observation": {"rho": [1]}, "episode_id": "nope"})
        self.assertEqual((e.exception.status, e.exception.kind), (404, "unknown_episode"))
        self.assertIn("nope", e.exception.message)
        wrong = Connection(self.server.url, api_key="wrong")
        self.addCleanup(wrong.close)
        with self.assertRaises(ServerError) as e:
            wrong.request("GET", "/v1/models")
        self.assertEqual((e.exception.status, e.exception.kind), (401, "unauthorized"))
        with self.assertRaises(ServerError) as e:
            c.request("POST", "/act", {})
        self.assertEqual(e.exception.status, 422)
        self.assertEqual(c.opened, 1, "errors keep the connection")


class Draining(http.server.BaseHTTPRequestHandler):
    """Answers 503 (as grid-agent while it drains) the first `fails` times, then 200."""
    protocol_version = "HTTP/1.1"
    fails, seen = 2, []

    def do_GET(self):
        Draining.seen.append(time.monotonic())
        if len(Draining.seen) <= Draining.fails:
            body, status = b'{"error": "the server is shutting down", "kind": "unavailable"}', 503
        else:
            body, status = b'{"ok": true}', 200
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):
        pass


class BackOff(unittest.TestCase):
    def serve(self, fails):
        Draining.fails, Draining.seen = fails, []
        srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Draining)
        threading.Thread(target=srv.serve_forever, daemon=True).start()
        self.addCleanup(srv.server_close)
        self.addCleanup(srv.shutdown)
        return f"http://127.0.0.1:{srv.server_address[1]}"

    def test_a_503_is_retried_with_back_off(self):
        c = Connection(self.serve(2), retries=3, backoff=0.1)
        self.addCleanup(c.close)
        self.assertEqual(c.request("GET", "/x"), {"ok": True})
        gaps = [b - a for a, b in zip(Draining.seen, Draining.seen[1:], strict=False)]
        self.assertEqual(len(Draining.seen), 3)
        self.assertGreaterEqual(gaps[0], 0.09)
        self.assertGreaterEqual(gaps[1], 0.19, "the wait doubles")

    def test_the_retries_are_bounded(self):
        c = Connection(self.serve(99), retries=2, backoff=0.01)
        self.addCleanup(c.close)
        with self.assertRaises(ServerError) as e:
            c.request("GET", "/x")
        self.assertEqual((e.exception.status, e.exception.kind), (503, "unavailable"))
        self.assertEqual(len(Draining.seen), 3, "the first try and two retries")

    def test_a_bad_url_is_refused(self):
        with self.assertRaises(ValueError):
            Connection("127.0.0.1:8080")


if __name__ == "__main__":
    unittest.main()
