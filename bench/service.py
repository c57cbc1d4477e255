"""Load benchmark of the HTTP service on loopback (not a test).

Run: ``.venv/bin/python bench/service.py [--seconds 20] [--clients 32]``.

Starts ``loom serve`` on 127.0.0.1 (SQLite, and PostgreSQL where a throwaway
server can be started), stores the paper's harness, then for each backend runs
two bounded phases of ``--clients`` concurrent keep-alive clients for
``--seconds`` each: uniqueness queries (``GET …/uniqueness?length_tol=0.01``)
and synchronous graph matches (``POST …/matches``, 9-segment graph). Prints
requests/s, p50/p99 latency and errors per phase. Targets (2 cores): ≥ 200
uniqueness requests/s with p99 < 100 ms, 0 errors.
"""

from __future__ import annotations

import argparse
import asyncio
import http.client
import json
import os
import random
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from graphs.examples import observe, paper_harness  # noqa: E402
from graphs.topology import build_topology  # noqa: E402


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _request(conn: http.client.HTTPConnection, method: str, path: str, body: bytes | None):
    headers = {"content-type": "application/json"} if body is not None else {}
    conn.request(method, path, body=body, headers=headers)
    response = conn.getresponse()
    data = response.read()
    return response.status, data


def _start(env: dict[str, str], port: int, log: Path) -> subprocess.Popen:
    process = subprocess.Popen(
        [sys.executable, "-m", "service.cli", "serve", "--port", str(port)],
        env=env,
        stdout=log.open("wb"),
        stderr=subprocess.STDOUT,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
            if _request(conn, "GET", "/readyz", None)[0] == 200:
                return process
        except OSError:
            time.sleep(0.1)
    process.kill()
    raise SystemExit(f"the service did not start: {log.read_text()[-1000:]}")


async def _client(port: int, raw: bytes, stop: float, out: list[float]) -> int:
    """One keep-alive client on asyncio streams (cheap on CPU, unlike threads)."""
    errors = 0
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    try:
        while time.monotonic() < stop:
            start = time.perf_counter()
            writer.write(raw)
            await writer.drain()
            status_line = await reader.readline()
            length = 0
            while True:
                line = await reader.readline()
                if line in (b"\r\n", b""):
                    break
                name, _, value = line.partition(b":")
                if name.strip().lower() == b"content-length":
                    length = int(value)
            await reader.readexactly(length)
            out.append(time.perf_counter() - start)
            errors += not status_line.startswith((b"HTTP/1.1 200", b"HTTP/1.1 201"))
    finally:
        writer.close()
    return errors


def _phase(port: int, method: str, path: str, body: bytes | None, clients: int, seconds: float):
    head = f"{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n"
    if body is not None:
        head += f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n"
    raw = (head + "\r\n").encode() + (body or b"")
    latencies: list[float] = []

    async def run() -> int:
        stop = time.monotonic() + seconds
        results = await asyncio.gather(
            *(_client(port, raw, stop, latencies) for _ in range(clients)), return_exceptions=True
        )
        return sum(r if isinstance(r, int) else 1 for r in results)

    began = time.monotonic()
    errors = asyncio.run(run())
    elapsed = time.monotonic() - began
    latencies.sort()
    p = statistics.quantiles(latencies, n=100) if len(latencies) > 1 else [0.0] * 99
    return len(latencies) / elapsed, p[49] * 1e3, p[98] * 1e3, errors, len(latencies)


def _graph() -> bytes:
    g = observe(build_topology(paper_harness()), rng=random.Random(1), noise=0.05).graph
    return json.dumps(
        {
            "nodes": [{"id": n} for n in g.nodes],
            "segments": [
                {"id": e.id, "from": e.a, "to": e.b, "length": e.length} for e in g.segments
            ],
        }
    ).encode()


def _backends(folder: Path) -> list[tuple[str, str, object]]:
    backends: list[tuple[str, str, object]] = [("sqlite", f"sqlite:///{folder / 'loom.db'}", None)]
    script = REPO / "scripts" / "pg-throwaway.sh"
    pg = folder / "pg"
    folder.chmod(0o755)
    started = subprocess.run(
        [str(script), "start", str(pg), str(_port())], capture_output=True, text=True
    )
    if started.returncode == 0:
        backends.append(("postgresql", started.stdout.strip(), pg))
    else:
        print(f"(PostgreSQL skipped: {started.stderr.strip()[:200]})")
    return backends


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--clients", type=int, default=32)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="loom-bench-"))
    graph = _graph()
    print(f"{args.clients} clients, {args.seconds:.0f} s per phase, loopback, 2 cores\n")
    header = f"{'backend':<11} {'phase':<12} {'req/s':>8} {'p50 ms':>8} {'p99 ms':>8} {'errors':>7}"
    print(header)
    print("-" * len(header))
    for backend, url, pg_dir in _backends(folder):
        port = _port()
        env = {
            **os.environ,
            "LOOM_DATABASE_URL": url,
            "LOOM_DATA_DIR": str(folder / backend),
            "LOOM_LOG_LEVEL": "WARNING",
        }
        server = _start(env, port, folder / f"{backend}.log")
        try:
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
            status, data = _request(
                conn, "POST", "/v1/topologies", json.dumps(paper_harness().to_json_dict()).encode()
            )
            assert status == 201, data
            tid = json.loads(data)["id"]
            phases = [
                ("uniqueness", "GET", f"/v1/topologies/{tid}/uniqueness?length_tol=0.01", None),
                ("match", "POST", f"/v1/topologies/{tid}/matches?k=1", graph),
            ]
            for label, method, path, body in phases:
                rate, p50, p99, errors, _ = _phase(
                    port, method, path, body, args.clients, args.seconds
                )
                print(
                    f"{backend:<11} {label:<12} {rate:>8.1f} {p50:>8.1f} {p99:>8.1f} {errors:>7}",
                    flush=True,
                )
        finally:
            server.terminate()
            server.wait(30)
            if pg_dir is not None:
                subprocess.run([str(REPO / "scripts" / "pg-throwaway.sh"), "stop", str(pg_dir)])
    print("\ntarget: uniqueness >= 200 req/s with p99 < 100 ms and 0 errors (2 cores)")


if __name__ == "__main__":
    main()
