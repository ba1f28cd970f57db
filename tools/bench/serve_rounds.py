"""Side-by-side serving benchmark: servers (a `grid-agent` binary and a model folder each) are
run in alternation, one at a time, for several rounds of the load generator
(`tests/examples/load.rs`) on every case (mode x clients); the table gives each server's range
over the rounds (p50 / p99 ms, the p99 of the decision time the answers report, requests per
second), its server CPU per request (from /proc/<pid>/stat) and the ratio of the median
requests per second to the first server's.
Alternating matters on a shared machine: its speed drifts by tens of percent within minutes.

    cargo build --release -p server && cargo build --release -p gridagent-e2e --example load
    .venv/bin/python tools/bench/serve_rounds.py \
        --server before=/tmp/grid-agent-old:/tmp/old-model --server after=target/release/grid-agent:models/l2rpn_wcci_2020 \
        --rounds 8 --cases http:1,http:4,http:16,http:64,http-episode:64

A server may add flags: `--server name=BIN:MODEL:--max-batch 1`.
"""
import argparse
import json
import os
import pathlib
import signal
import socket
import statistics
import subprocess
import sys
import time
import urllib.request

ROOT = pathlib.Path(__file__).resolve().parents[2]
TICK = os.sysconf("SC_CLK_TCK")
WARMUP = 20  # the load generator's default warm-up requests per client


def cpu_seconds(pid):
    fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK  # utime + stime


def wait_ready(url, proc, timeout=30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            sys.exit(f"serve_rounds: the server exited with {proc.returncode} before it was ready")
        try:
            with urllib.request.urlopen(url, timeout=1) as r:
                if r.status == 200:
                    return
        except OSError:
            pass
        time.sleep(0.1)
    sys.exit(f"serve_rounds: {url} did not answer 200 within {timeout:.0f} s")


def listening(addr):
    host, port = addr.rsplit(":", 1)
    try:
        with socket.create_connection((host, int(port)), timeout=1):
            return True
    except OSError:
        return False


def one_run(server, mode, clients, requests, load, env):
    binary, model, extra = server
    http, grpc = "127.0.0.1:18080", "127.0.0.1:15051"
    # a server left running on a port would answer in this one's place (its own fails to bind)
    for addr in (http, grpc):
        if listening(addr):
            sys.exit(f"serve_rounds: something already listens on {addr}; stop it first (`ss -ltnp 'sport = :{addr.rsplit(':', 1)[1]}'` names it)")
    cmd = [binary, "serve", "--model", model, "--http", http, "--grpc", grpc, *extra]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    try:
        wait_ready(f"http://{http}/readyz", proc)
        t0 = cpu_seconds(proc.pid)
        out = subprocess.run(
            [load, "--mode", mode, "--clients", str(clients), "--requests", str(requests), "--http", http, "--grpc", grpc],
            cwd=ROOT, capture_output=True, text=True, env=env,
        )
        t1 = cpu_seconds(proc.pid)
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    if out.returncode != 0:
        sys.exit(f"serve_rounds: the load generator failed ({mode}, {clients} clients): {out.stderr.strip()[-500:]}")
    r = json.loads(out.stdout.strip().splitlines()[-1])
    r["cpu_ms"] = (t1 - t0) * 1e3 / (requests + WARMUP * clients)
    return r


def span(xs, fmt="{:.2f}"):
    lo, hi = min(xs), max(xs)
    return fmt.format(lo) if fmt.format(lo) == fmt.format(hi) else f"{fmt.format(lo)}–{fmt.format(hi)}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--server", action="append", required=True, help="NAME=BINARY:MODEL[:FLAGS]")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--cases", default="http:1,http:4,http:16,http:64,http-episode:1,http-episode:4,http-episode:16,http-episode:64,grpc:1,grpc:4,grpc:16,grpc:64")
    ap.add_argument("--requests", type=int, default=2000)
    ap.add_argument("--load", default="target/release/examples/load")
    ap.add_argument("--json", help="write every run here")
    args = ap.parse_args()

    servers = {}
    for s in args.server:
        name, _, rest = s.partition("=")
        parts = rest.split(":", 2)
        if not name or len(parts) < 2:
            ap.error(f"--server {s!r}: expected NAME=BINARY:MODEL[:FLAGS]")
        servers[name] = (parts[0], parts[1], parts[2].split() if len(parts) > 2 else [])
    cases = []
    for c in args.cases.split(","):
        mode, _, n = c.partition(":")
        cases.append((mode, int(n)))
    env = dict(os.environ)
    if "ORT_DYLIB_PATH" not in env:
        found = sorted(ROOT.glob(".venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so*"))
        if found:
            env["ORT_DYLIB_PATH"] = str(found[0])

    runs = {(name, case): [] for name in servers for case in cases}
    for k in range(args.rounds):
        for case in cases:
            # the order of the servers turns each round, so neither always runs first
            names = list(servers)
            names = names[k % len(names):] + names[: k % len(names)]
            for name in names:
                r = one_run(servers[name], case[0], case[1], args.requests, args.load, env)
                runs[(name, case)].append(r)
                print(f"round {k + 1} {case[0]} {case[1]:>3} {name:>8}: p50 {r['p50_ms']:.2f} p99 {r['p99_ms']:.2f} "
                      f"max {r['max_ms']:.2f} ms (decision p99 {r['decision_p99_ms']:.2f}), {r['requests_per_s']:.0f} req/s, "
                      f"cpu {r['cpu_ms']:.3f} ms/req", file=sys.stderr, flush=True)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({f"{n}|{m}|{c}": v for (n, (m, c)), v in runs.items()}, indent=1))

    first = next(iter(servers))
    head = "| mode | clients | " + " | ".join(f"{n} p50 / p99 ms | {n} decision p99 ms | {n} req/s | {n} CPU ms/req" for n in servers)
    head += "".join(f" | req/s {n} / {first}" for n in list(servers)[1:]) + " |"
    print(head)
    print("|---|---:|" + "---:|" * (4 * len(servers) + len(servers) - 1))
    for case in cases:
        row = f"| {case[0]} | {case[1]} |"
        med = {}
        for n in servers:
            rs = runs[(n, case)]
            med[n] = statistics.median(r["requests_per_s"] for r in rs)
            row += (f" {span([r['p50_ms'] for r in rs])} / {span([r['p99_ms'] for r in rs])} | {span([r['decision_p99_ms'] for r in rs])} |"
                    f" {span([r['requests_per_s'] for r in rs], '{:.0f}')} | {span([r['cpu_ms'] for r in rs], '{:.3f}')} |")
        row += "".join(f" {med[n] / med[first]:.2f} |" for n in list(servers)[1:])
        print(row)


if __name__ == "__main__":
    main()
