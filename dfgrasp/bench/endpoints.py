"""The LLM endpoints of a run: checked before it starts, recorded in ``run.json``.

Each model's endpoint (provider, base URL with any credentials redacted, model id; never the
key) is recorded when a run starts and again on each resume. A resume against another endpoint
would mix the answers of two servers under one model name, so it is refused unless allowed.
"""

from __future__ import annotations

from pathlib import Path

from dfgrasp.bench.run_folder import RUN_FILE, read_run_json
from dfgrasp.bench.suite import Suite
from dfgrasp.errors import ConfigError
from dfgrasp.reasoning.models import check_reachable
from dfgrasp.reasoning.models.registry import resolve

Endpoints = dict[str, dict[str, str]]


def prepare(suite: Suite, run_dir: Path | None, allow_change: bool = False) -> Endpoints:
    """The endpoints of the suite's models, after refusing a resume whose endpoints changed
    (unless ``allow_change``) and, if the suite asks, a model whose server cannot be reached.
    ``run_dir`` None: a new run."""
    models = suite.llm_models()
    endpoints = {name: resolve(name).record() for name in models}
    if run_dir is not None and (Path(run_dir) / RUN_FILE).exists() and not allow_change:
        changed = changes(recorded_endpoints(read_run_json(run_dir)), endpoints)
        if changed:
            raise ConfigError(
                f"{run_dir} was run against other endpoints: {'; '.join(changed)}. Resuming "
                "would mix the answers of two servers under one model name; start a new run, "
                "or pass --allow-endpoint-change to continue (run.json records the change)"
            )
    if suite.llm.check_reachable:
        check_reachable(models)
    return endpoints


def recorded_endpoints(meta: dict) -> Endpoints:
    """The endpoints a run last ran against: its latest resume's, else its start's (empty
    when run.json records none)."""
    for entry in reversed(meta.get("resumed", [])):
        if isinstance(entry, dict) and isinstance(entry.get("endpoints"), dict):
            return entry["endpoints"]
    recorded = meta.get("endpoints", {})
    return recorded if isinstance(recorded, dict) else {}


def changes(old: Endpoints, new: Endpoints) -> list[str]:
    """``model: old -> new`` for every model whose endpoint differs, or that run.json does not
    record (deleted from it: the check must not pass for want of a record)."""
    return [f"{name}: {_shown(old[name]) if name in old else 'not recorded'} before, "
            f"{_shown(new[name])} now"
            for name in sorted(new) if old.get(name) != new[name]]


def _shown(endpoint: dict[str, str]) -> str:
    if not isinstance(endpoint, dict):
        return f"{endpoint!r:.60}"
    url = endpoint.get("base_url") or "no URL"
    return f"{endpoint.get('provider')} at {url}, model {endpoint.get('model_id')!r}"
