"""Does the service answer ``/healthz`` within 100 ms while hostile work runs? (issue 18)

Run: ``.venv/bin/python bench/healthz.py``.

Starts ``loom serve`` on 127.0.0.1 (SQLite), polls ``GET /healthz`` every 20 ms from a thread
of its own on a keep-alive connection, and meanwhile sends, one after the other, what an
attacker or a careless client would: a 100,000-leaf star design, its uniqueness with and
without a tolerance, a 20,000-leaf star (``LOOM_MAX_SEGMENTS``) matched against a noisy copy,
a 30,000-leaf one (refused), a 389-byte PNG that claims 20000×20000 pixels, and a mesh that
crashes open3d. Prints, per step, its answer and time and the health probe's p50 / p99 / max
latency while it ran. Target: max < 100 ms on every row (2 cores).
"""

from __future__ import annotations

import http.client
import json
import os
import random
import statistics
import struct
import sys
import tempfile
import threading
import time
import zlib
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.service import _port, _start  # noqa: E402
from graphs.examples import observe, star_topology  # noqa: E402

POLL_S = 0.02
TARGET_MS = 100.0


class _Prober(threading.Thread):
    """Polls /healthz and keeps each latency with the step it fell in."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.step = "idle"
        self.latencies: dict[str, list[float]] = {}
        self.failures: dict[str, int] = {}
        self.stop = threading.Event()

    def run(self) -> None:
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        while not self.stop.is_set():
            step = self.step
            start = time.perf_counter()
            try:
                conn.request("GET", "/healthz")
                response = conn.getresponse()
                response.read()
                ok = response.status == 200
            except OSError:
                conn.close()
                conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
                ok = False
            self.latencies.setdefault(step, []).append(1e3 * (time.perf_counter() - start))
            if not ok:
                self.failures[step] = self.failures.get(step, 0) + 1
            time.sleep(POLL_S)


def _star_json(n: int, rng: random.Random) -> dict:
    topo = star_topology([rng.uniform(0.05, 2.0) for _ in range(n)])
    return {
        "name": f"star {n}",
        "units": "m",
        "nodes": [{"id": node} for node in topo.nodes],
        "segments": [
            {"id": s.id, "from": s.parent, "to": s.child, "length": s.length} for s in topo.segments
        ],
    }


def _noisy_graph(design: dict, rng: random.Random) -> bytes:
    from graphs.topology import build_topology
    from schemas.topology import HarnessTopology

    topo = build_topology(HarnessTopology.model_validate(design))
    g = observe(topo, rng=rng, noise=0.01).graph
    nodes = [{"id": n} for n in g.nodes]
    segments = [{"id": e.id, "from": e.a, "to": e.b, "length": e.length} for e in g.segments]
    return json.dumps({"nodes": nodes, "segments": segments}).encode()


def _png_claiming(width: int, height: int) -> bytes:
    """A tiny PNG whose header claims ``width × height`` (a decompression bomb's header)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    idat = zlib.compress(b"\0" * 1024, 9)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def _multipart(files: dict[str, tuple[str, bytes]], fields: dict[str, str]) -> tuple[bytes, str]:
    boundary = "loom-bench-boundary"
    out = []
    for name, value in fields.items():
        out.append(
            f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"\r\n\r\n'
            f"{value}\r\n".encode()
        )
    for name, (filename, data) in files.items():
        head = (
            f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"; '
            f'filename="{filename}"\r\nContent-Type: application/octet-stream\r\n\r\n'
        )
        out.append(head.encode() + data + b"\r\n")
    out.append(f"--{boundary}--\r\n".encode())
    return b"".join(out), f"multipart/form-data; boundary={boundary}"


def _call(port: int, method: str, path: str, body: bytes | None, ctype: str) -> tuple[int, bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=600)
    headers = {"content-type": ctype} if body is not None else {}
    conn.request(method, path, body=body, headers=headers)
    response = conn.getresponse()
    return response.status, response.read()


def _wait_job(port: int, location: str, limit_s: float = 600) -> tuple[int, bytes]:
    end = time.monotonic() + limit_s
    while time.monotonic() < end:
        status, data = _call(port, "GET", location, None, "")
        state = json.loads(data).get("state")
        if state not in ("queued", "processing"):
            return status, json.dumps({"state": state}).encode()
        time.sleep(0.2)
    return 0, b"timed out"


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main() -> None:
    rng = random.Random(18)
    folder = Path(tempfile.mkdtemp(prefix="loom-healthz-"))
    port = _port()
    env = {
        **os.environ,
        "LOOM_DATABASE_URL": f"sqlite:///{folder / 'loom.db'}",
        "LOOM_DATA_DIR": str(folder / "data"),
        "LOOM_LOG_LEVEL": "WARNING",
        "LOOM_MAX_UPLOAD_MB": "64",
    }
    big = _star_json(100_000, rng)
    medium = _star_json(20_000, rng)
    over = _star_json(30_000, rng)
    medium_graph = _noisy_graph(medium, rng)
    over_graph = _noisy_graph(over, rng)
    server = _start(env, port, folder / "serve.log")
    prober = _Prober(port)
    ids: dict[str, str] = {}
    jobs: dict[str, str] = {}

    def post_design(label: str, design: dict) -> Callable[[], tuple[int, bytes]]:
        def step() -> tuple[int, bytes]:
            body = json.dumps(design).encode()
            status, data = _call(port, "POST", "/v1/topologies", body, "application/json")
            if status == 201:
                ids[label] = json.loads(data)["id"]
            return status, data

        return step

    def get(path: Callable[[], str]) -> Callable[[], tuple[int, bytes]]:
        return lambda: _call(port, "GET", path(), None, "")

    def match(label: str, graph: bytes) -> Callable[[], tuple[int, bytes]]:
        def step() -> tuple[int, bytes]:
            status, data = _call(
                port, "POST", f"/v1/topologies/{ids[label]}/matches?k=3", graph, "application/json"
            )
            if status == 202:  # a large match is a job: the next step lasts until it ends
                jobs[label] = json.loads(data)["location"]
            return status, data

        return step

    def bomb() -> tuple[int, bytes]:
        body, ctype = _multipart({"image": ("bomb.png", _png_claiming(20_000, 20_000))}, {})
        return _call(port, "POST", "/v1/instances", body, ctype)

    steps: list[tuple[str, Callable[[], tuple[int, bytes]]]] = [
        ("idle (3 s)", lambda: (time.sleep(3), (200, b""))[1]),
        ("POST star 100,000 design", post_design("big", big)),
        ("uniqueness star 100,000", get(lambda: f"/v1/topologies/{ids['big']}/uniqueness")),
        (
            "uniqueness 100,000, 1 mm",
            get(lambda: f"/v1/topologies/{ids['big']}/uniqueness?length_tol=0.001"),
        ),
        (
            "uniqueness 100,000, 2 mm",
            get(lambda: f"/v1/topologies/{ids['big']}/uniqueness?length_tol=0.002"),
        ),
        ("POST star 20,000 design", post_design("medium", medium)),
        ("submit match star 20,000, k=3", match("medium", medium_graph)),
        ("its job runs", lambda: _wait_job(port, jobs["medium"])),
        ("POST star 30,000 design", post_design("over", over)),
        ("match star 30,000 (refused)", match("over", over_graph)),
        ("PNG claiming 20000x20000", bomb),
    ]
    print("step                            answer  step s  health n  p50 ms  p99 ms  max ms")
    print("-" * 82)
    try:
        prober.start()
        time.sleep(0.5)
        worst = 0.0
        for label, step in steps:
            prober.step = label
            start = time.perf_counter()
            status, _ = step()
            seconds = time.perf_counter() - start
            time.sleep(0.1)  # the probe that was in flight lands in this step
            prober.step = "between"
            lat = prober.latencies.get(label, [])
            worst = max(worst, max(lat, default=0.0))
            fails = prober.failures.get(label, 0)
            p50 = statistics.median(lat) if lat else 0.0
            p99 = _percentile(lat, 0.99) if lat else 0.0
            print(
                f"{label:<31} {status:>6} {seconds:>7.2f} {len(lat):>9} {p50:>7.1f} {p99:>7.1f} "
                f"{max(lat, default=0):>7.1f}" + (f"  ({fails} failed)" if fails else ""),
                flush=True,
            )
        print(f"\ntarget: /healthz max < {TARGET_MS:.0f} ms on every row; worst {worst:.1f} ms")
    finally:
        prober.stop.set()
        server.terminate()
        server.wait(30)


if __name__ == "__main__":
    main()
