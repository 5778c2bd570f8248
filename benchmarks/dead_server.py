"""What a dead LLM server costs a run, with the circuit breaker and without it.

A loopback server takes every connection and request and never answers. The same small suite
(``--produce`` x one instance x ``--repeats``, method reasoning-only, model qwen14b pointed at
that server) runs twice through ``dfgrasp.bench.runner.run``: with the default breaker
threshold, and with the breaker out of reach (threshold 10**6), both at ``--timeout`` seconds
per attempt and the default 5 attempts. Prints requests sent, wall time and error rows of each
and their ratios.

    python benchmarks/dead_server.py [--produce strawberry,apple] [--repeats 3] [--timeout 2]
        [--workers 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import socketserver
import tempfile
import threading
import time
from pathlib import Path


class _Silent(socketserver.BaseRequestHandler):
    """Reads what the client sends and answers nothing until the server stops."""

    def handle(self) -> None:
        self.request.settimeout(0.1)
        while not self.server.stopping.is_set():
            try:
                chunk = self.request.recv(65536)
            except TimeoutError:
                continue
            if not chunk:
                return
            if chunk.startswith(b"POST"):
                with self.server.lock:
                    self.server.posts += 1


def _server() -> socketserver.ThreadingTCPServer:
    server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), _Silent)
    server.daemon_threads = True
    server.block_on_close = False
    server.stopping, server.lock, server.posts = threading.Event(), threading.Lock(), 0
    threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05},
                     daemon=True).start()
    return server


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--produce", default="strawberry,apple")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=2.0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    from dfgrasp.env.instances import ensure_instances
    from dfgrasp.bench.results import read_rows
    from dfgrasp.bench.runner import run
    from dfgrasp.bench.suite import Suite
    from dfgrasp.reasoning.models import ClientSettings

    produce = tuple(args.produce.split(","))
    ensure_instances(list(produce), 1, progress=False)  # made once, outside the timing
    root = Path(tempfile.mkdtemp(prefix="dead-server-"))
    os.environ["DFGRASP_CACHE_DIR"] = str(root / "cache")  # answers are never cached anyway
    settings = ClientSettings(timeout_s=args.timeout, check_reachable=False)
    results = {}
    for label, threshold in (("breaker", settings.breaker_threshold), ("no breaker", 10**6)):
        server = _server()
        os.environ["DFGRASP_QWEN14B_BASE_URL"] = f"http://127.0.0.1:{server.server_address[1]}/v1"
        suite = Suite(name="dead-server", produce=produce, instances=1, repeats=args.repeats,
                      models=("qwen14b",), methods=("reasoning-only",), force_laws=("coulomb",),
                      llm=dataclasses.replace(settings, breaker_threshold=threshold))
        start = time.perf_counter()
        outcome = run(suite, root / label.replace(" ", "-"), workers=args.workers,
                      progress=False)
        wall = time.perf_counter() - start
        server.stopping.set()
        server.shutdown()
        server.server_close()
        rows = read_rows(outcome.run_dir)
        errors = sum(r.outcome == "error" for r in rows)
        results[label] = (server.posts, wall)
        print(f"{label:>10}: {len(rows)} episodes, {errors} error rows, {server.posts} requests "
              f"sent, {wall:.1f} s (threshold {threshold}, timeout {args.timeout:g} s, "
              f"{settings.attempts} attempts, {args.workers} workers)")
    (p_on, t_on), (p_off, t_off) = results["breaker"], results["no breaker"]
    print(f"without the breaker: {p_off / max(p_on, 1):.1f}x the requests, "
          f"{t_off / t_on:.1f}x the wall time")


if __name__ == "__main__":
    main()
