"""No API key reaches anything `bench` writes or prints, whichever way a server echoes it.

A key is planted through the key variable or inside the base URL, as its userinfo
(``http://user:KEY@host``) or in its query (``http://host/v1?api_key=KEY``), a loopback
server echoes the request's Authorization header and path in its 401 or 503 bodies or inside
its replies, and every file under the test's folder (run folder, LLM cache, assets) and all
that was printed is scanned for the key, raw and as HTTP Basic auth sends it.
"""

from __future__ import annotations

import base64
import json

import pytest

from dfgrasp.cli import main
from tests.bench.hermetic import copy_instances, offline_env
from tests.reasoning.conftest import FakeServer

KEY = "sk-planted-SECRET-0123456789abcdef"
USER = "dfgrasp-user"


class EchoingServer(FakeServer):
    """Echoes the Authorization header and the path it was sent: in a ``status`` error body,
    or (status 200) appended to the answer the offline table model would give, which still
    parses."""

    def __init__(self, status: int) -> None:
        super().__init__("openai")
        self.status = status

    def respond(self, body: dict):
        auth = self._local.headers.get("Authorization", "")
        path = self._local.path
        if self.status != 200:
            text = json.dumps({"error": "rejected", "path": path,
                               "headers": {"Authorization": auth}})
            return self.status, {}, text.encode(), 0.0
        text = f"{self._table_answer(body)}\n(request to {path} carried Authorization: {auth})"
        return 200, {}, json.dumps(self._wire_reply(text, None)).encode(), 0.0


@pytest.fixture
def workspace(tmp_path, monkeypatch, generated):
    offline_env(monkeypatch, tmp_path)
    copy_instances(generated, ["apple"], tmp_path / "assets")
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(tmp_path / "assets"))
    return tmp_path


def plant(route: str, server: EchoingServer, monkeypatch) -> tuple[str, list[str]]:
    """Point a model at ``server`` with the key planted by ``route``; the model and the
    strings that must never appear."""
    if route == "key-variable":
        monkeypatch.setenv("DFGRASP_GPT4O_BASE_URL", server.url)
        monkeypatch.setenv("DFGRASP_GPT4O_API_KEY", KEY)
        return "gpt4o", [KEY]
    if route == "url-query":
        monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", f"{server.url}?api_key={KEY}")
        return "qwen14b", [KEY]
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL",
                       server.url.replace("http://", f"http://{USER}:{KEY}@"))
    return "qwen14b", [KEY, base64.b64encode(f"{USER}:{KEY}".encode()).decode()]


def sent_secret(route: str, request: dict) -> str:
    """Where the planted key went to the server: the URL's query, or the Authorization."""
    if route == "url-query":
        return request["path"]
    return request["headers"]["Authorization"]


def scan(root, printed: str, secrets: list[str]) -> str:
    """Everything written under ``root`` and ``printed``, as one text; fails on a secret."""
    seen = [printed]
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        data = path.read_bytes()
        for secret in secrets:
            assert secret.encode() not in data, f"{secret!r} leaked into {path}"
        seen.append(data.decode("utf-8", errors="replace"))
    for secret in secrets:
        assert secret not in printed, f"{secret!r} was printed"
    return "\n".join(seen)


@pytest.mark.parametrize("route", ["key-variable", "url-userinfo", "url-query"])
@pytest.mark.parametrize("status", [200, 401, 503], ids=["in-replies", "401-body", "503-body"])
def test_a_planted_key_reaches_no_file_and_no_output(workspace, monkeypatch, capsys, route,
                                                     status):
    server = EchoingServer(status)
    try:
        model, secrets = plant(route, server, monkeypatch)
        code = main(["run", "--produce", "apple", "--instances", "1", "--methods",
                     "reasoning-only", "--force-laws", "coulomb", "--models", model, "--out",
                     str(workspace / "runs"),
                     "--workers", "1", "--no-progress", "--llm-attempts", "2"])
    finally:
        server.close()
    printed = "".join(capsys.readouterr())
    sent = sent_secret(route, server.requests[0])
    assert any(secret in sent for secret in secrets)  # the key did go to the server
    if route == "url-query":  # the path joined before the query, which arrived whole
        assert server.requests[0]["path"] == f"/v1/chat/completions?api_key={KEY}"
    (run_dir,) = (workspace / "runs").iterdir()
    rows = [json.loads(line) for line in (run_dir / "episodes.jsonl").read_text().splitlines()]
    assert len(rows) == 1 and code != 2
    everything = scan(workspace, printed, secrets)
    assert "[redacted]" in everything  # the echo arrived and was redacted, not lost
    run_json = json.loads((run_dir / "run.json").read_text())
    assert run_json["endpoints"][model]["base_url"] in (
        server.url, server.url.replace("http://", "http://[redacted]@"),
        f"{server.url}?api_key=[redacted]")
    if status == 200:
        assert all(r["outcome"] != "error" for r in rows), [r["reason"] for r in rows]
        assert list((workspace / "default-cache" / "llm").rglob("*.json"))  # cached, redacted
        assert "[redacted]" in (run_dir / "llm_calls.jsonl").read_text()
    else:
        assert all(r["outcome"] == "error" and f"HTTP {status}" in r["error"] for r in rows)


def test_list_models_prints_no_credentials_of_a_base_url(workspace, monkeypatch, capsys):
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", f"http://{USER}:{KEY}@gpu-box:8000/v1")
    monkeypatch.setenv("DFGRASP_GPT4O_API_KEY", KEY)
    assert main(["list", "models"]) == 0
    out = capsys.readouterr().out
    assert KEY not in out and USER not in out
    assert "http://[redacted]@gpu-box:8000/v1" in out


def test_list_models_prints_no_key_of_a_base_urls_query(workspace, monkeypatch, capsys):
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", f"http://gpu-box:8000/v1?api_key={KEY}")
    assert main(["list", "models"]) == 0
    out = capsys.readouterr().out
    assert KEY not in out and "http://gpu-box:8000/v1?api_key=[redacted]" in out


def test_a_malformed_base_url_is_refused_without_its_credentials(workspace, monkeypatch, capsys):
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", f"ftp://{USER}:{KEY}@gpu-box/v1")
    assert main(["run", "--produce", "apple", "--instances", "1", "--methods",
                 "reasoning-only", "--models", "qwen14b", "--out", str(workspace / "runs"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "must start with http:// or https://" in err and KEY not in err
