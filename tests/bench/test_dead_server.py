"""A dead or broken LLM server: the circuit breaker ends a run quickly, across worker
processes, with error rows that say why, exit status 3 and one line; the reachability check
refuses a closed port up front; a resume runs the dead server's episodes again, and refuses a
changed endpoint unless allowed. Also the ``[llm]`` suite keys and ``--llm-*`` flags."""

from __future__ import annotations

import json
import socket
import threading
import time
from pathlib import Path

import pytest

from dfgrasp.bench.results import read_rows
from dfgrasp.bench.run_folder import read_run_json
from dfgrasp.cli import main
from tests.bench.hermetic import copy_instances, offline_env
from tests.reasoning.conftest import FakeServer

THRESHOLD = 2
ATTEMPTS = 3
REPEATS = 3
PRODUCE = ("strawberry", "apple")
EPISODES = len(PRODUCE) * REPEATS
SUITE = f"""\
produce = {json.dumps(list(PRODUCE))}
instances = 1
repeats = {REPEATS}
models = ["qwen14b"]
methods = ["reasoning-only"]
force_laws = ["coulomb"]

[llm]
timeout_s = 0.3
attempts = {ATTEMPTS}
breaker_threshold = {THRESHOLD}
check_reachable = false
"""


def _whole_post(data: bytes) -> bool:
    """Whether ``data`` holds a whole POST, its headers and its ``Content-Length`` of body (a
    socket closed with part of a request unread resets the connection instead)."""
    head, sep, body = data.partition(b"\r\n\r\n")
    if not (sep and head.startswith(b"POST")):
        return False
    lengths = [line.split(b":", 1)[1] for line in head.split(b"\r\n")
               if line.lower().startswith(b"content-length:")]
    return len(body) >= (int(lengths[0]) if lengths else 0)


class DeadServer:
    """Takes connections on 127.0.0.1 and reads every request whole, then never answers
    (``hang``) or closes the connection (``close``). ``posts`` counts the requests it was sent."""

    def __init__(self, mode: str) -> None:
        self.mode = mode
        self.posts = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._sock = socket.create_server(("127.0.0.1", 0))
        self._sock.settimeout(0.05)
        self._thread = threading.Thread(target=self._accept, daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self._sock.getsockname()[1]}/v1"

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self._sock.close()

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            threading.Thread(target=self._serve, args=(conn,), daemon=True).start()

    def _serve(self, conn: socket.socket) -> None:
        conn.settimeout(0.05)
        data = b""
        with conn:
            while not self._stop.is_set():
                try:
                    chunk = conn.recv(65536)
                except TimeoutError:
                    continue
                except OSError:
                    return
                if not chunk:
                    return  # the client gave up and hung up
                data += chunk
                if _whole_post(data):
                    with self._lock:
                        self.posts += 1
                    data = b""
                    if self.mode == "close":  # all read: the client sees the close, not a reset
                        return


@pytest.fixture
def workspace(tmp_path, monkeypatch, generated):
    offline_env(monkeypatch, tmp_path)
    copy_instances(generated, list(PRODUCE), tmp_path / "assets")
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(tmp_path / "assets"))
    suite = tmp_path / "dead.toml"
    suite.write_text(SUITE)
    return tmp_path, suite


def _run(*args: str) -> int:
    return main(["run", "--no-progress", *args])


def test_a_server_that_never_answers_trips_the_breaker_of_every_worker(
        workspace, monkeypatch, capsys):
    root, suite = workspace
    workers = 2
    server = DeadServer("hang")
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", server.url)
    start = time.monotonic()
    try:
        code = _run("--suite", str(suite), "--out", str(root / "runs"), "--workers", str(workers))
    finally:
        server.close()
    elapsed = time.monotonic() - start
    err = capsys.readouterr().err
    (run_dir,) = (root / "runs").iterdir()
    rows = read_rows(run_dir)
    assert code == 3
    assert len(rows) == EPISODES and all(r.model_unreachable for r in rows), rows
    assert all("qwen14b unreachable" in r.reason for r in rows)
    assert sum("no request was sent" in r.reason for r in rows) >= EPISODES - 2 * workers
    # Without the breaker every episode would send each question ATTEMPTS times (18 or more);
    # with it each process stops after THRESHOLD failures, give or take the requests that
    # were in flight together (the client allows 4).
    assert 0 < server.posts <= workers * (THRESHOLD + 4) < EPISODES * ATTEMPTS
    (line,) = [x for x in err.splitlines() if x.startswith("bench: error:")]
    assert "qwen14b unreachable: " in line and f"{EPISODES} episodes of qwen14b" in line
    assert f"bench run --resume {run_dir}" in line
    assert elapsed < 120  # loose: an unbroken retry loop is what it guards against


class ErrorServer(FakeServer):
    """Answers every request with HTTP ``status`` and ``headers``, as a broken or
    rate-limiting server does."""

    def __init__(self, status: int, headers: dict[str, str]) -> None:
        super().__init__("openai")
        self.status, self.headers = status, headers

    def respond(self, body: dict):
        return self.status, self.headers, b'{"error": "no"}', 0.0


@pytest.mark.parametrize(("status", "headers", "why"), [
    (500, {}, "answered HTTP 500"),
    (429, {"Retry-After": "86400"}, "Retry-After of 86400 s is past the"),
], ids=["500", "429-retry-after-a-day"])
def test_a_server_that_answers_only_errors_trips_the_breaker(workspace, monkeypatch, capsys,
                                                             status, headers, why):
    root, suite = workspace
    server = ErrorServer(status, headers)
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", server.url)
    try:
        code = _run("--suite", str(suite), "--out", str(root / "runs"), "--workers", "1")
    finally:
        server.close()
    (run_dir,) = (root / "runs").iterdir()
    rows = read_rows(run_dir)
    assert code == 3
    assert len(rows) == EPISODES and all(r.model_unreachable for r in rows), rows
    assert all("qwen14b unreachable" in r.reason and why in r.reason for r in rows)
    # a 5xx counts per attempt, a 429 per request that gave up on it at once: either way
    # THRESHOLD answers open the breaker, not ATTEMPTS for every question of every episode
    assert THRESHOLD <= len(server.requests) <= THRESHOLD + 4
    (line,) = [x for x in capsys.readouterr().err.splitlines() if x.startswith("bench: error:")]
    assert f"qwen14b unreachable: {THRESHOLD} consecutive failures" in line and why in line
    if status == 429:
        assert "rate limited: " in line


def test_a_server_that_drops_connections_then_a_resume_against_a_live_one(
        workspace, monkeypatch, capsys):
    root, suite = workspace
    dead = DeadServer("close")
    dead_url = dead.url
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", dead_url)
    try:
        assert _run("--suite", str(suite), "--out", str(root / "runs"), "--workers", "1") == 3
    finally:
        dead.close()
    (run_dir,) = (root / "runs").iterdir()
    rows = read_rows(run_dir)
    assert len(rows) == EPISODES and all(r.model_unreachable for r in rows)
    assert "Server disconnected" in rows[0].reason
    # one process: the failures of the first episode's questions open it, nothing after
    assert THRESHOLD <= dead.posts <= THRESHOLD + 4
    assert read_run_json(run_dir)["endpoints"] == {"qwen14b": {
        "provider": "openai-chat", "base_url": dead_url, "model_id": "Qwen/Qwen2.5-14B-Instruct"}}
    # the resume: refused against another endpoint, then allowed, it runs them again
    live = FakeServer("openai")
    try:
        monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", live.url)
        capsys.readouterr()
        assert _run("--resume", str(run_dir), "--workers", "1") == 2
        err = capsys.readouterr().err
        assert f"qwen14b: openai-chat at {dead_url}, model 'Qwen/Qwen2.5-14B-Instruct' before" in err
        assert f"openai-chat at {live.url}" in err and "--allow-endpoint-change" in err
        assert len(read_rows(run_dir)) == EPISODES and not live.requests  # nothing ran
        # --llm-* flags are allowed on a resume: they decide no answer
        assert _run("--resume", str(run_dir), "--workers", "1", "--allow-endpoint-change",
                    "--llm-timeout", "10") == 0
    finally:
        live.close()
    rows = read_rows(run_dir)
    assert len(rows) == len({r.key for r in rows}) == EPISODES
    assert not any(r.model_unreachable for r in rows), [r.reason for r in rows]
    assert live.requests
    meta = read_run_json(run_dir)
    assert meta["endpoints"]["qwen14b"]["base_url"] == dead_url  # what the run started with
    assert meta["resumed"][-1]["endpoints"]["qwen14b"]["base_url"] == live.url


def test_a_closed_port_is_refused_before_any_work(workspace, monkeypatch, capsys):
    root, _ = workspace
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", f"http://127.0.0.1:{port}/v1")
    assert _run("--produce", "lettuce", "--instances", "1", "--methods", "paper",
                "--models", "qwen14b", "--out", str(root / "runs")) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"bench: error: qwen14b: cannot connect to http://127.0.0.1:{port}/v1")
    assert "--no-reachability-check" in err
    assert not (root / "runs").exists() and not (root / "assets" / "lettuce").exists()


@pytest.mark.parametrize(("args", "message"), [
    (["--llm-attempts", "0"], "--llm-attempts: must be an integer >= 1, got '0'"),
    (["--llm-timeout", "-1"], "--llm-timeout: must be a number > 0, got '-1'"),
    (["--llm-breaker", "0"], "--llm-breaker: must be an integer >= 1, got '0'"),
])
def test_bad_llm_flags_are_refused(workspace, capsys, args, message):
    root, suite = workspace
    with pytest.raises(SystemExit) as exc:  # by the argument parser, before any work
        _run("--suite", str(suite), "--out", str(root / "runs"), *args)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err and not (root / "runs").exists()


def test_an_unknown_llm_suite_key_is_refused_naming_the_valid_ones(workspace, capsys):
    root, suite = workspace
    bad = Path(suite).with_name("bad.toml")
    bad.write_text(SUITE.replace("attempts =", "retries ="))
    assert _run("--suite", str(bad), "--out", str(root / "runs")) == 2
    err = capsys.readouterr().err
    assert "[llm] retries = 3: unknown key" in err
    assert "timeout_s, attempts, breaker_threshold, check_reachable" in err
