"""What decides a run's episodes, recorded when it starts and compared when it resumes.

A resume appends rows to the ones already written, so it must make them under the same
decisions: the suite (its hash: an edited ``run.json`` would change the seeds, methods or
instances of half the rows), the learned checkpoints (by SHA-256: another checkpoint would
mix two models' rows) and the MuJoCo release (contact physics differ between releases).
Where the episodes run (``executor``) and how long the LLM client waits (``llm``) decide no
row and may change. The endpoints are compared by ``bench.endpoints``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import mujoco

from dfgrasp.bench.results import plain
from dfgrasp.bench.suite import Suite
from dfgrasp.errors import ConfigError
from dfgrasp.learned.checkpoints import deciding_files

KEY = "decisions"  # the run.json key
UNDECIDING = ("executor", "llm")  # suite fields a resume may change


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def file_sha256(path: Path) -> str:
    """The file's SHA-256, or "missing" (a run without the file loads none of its models)."""
    return _sha256(Path(path).read_bytes()) if Path(path).is_file() else "missing"


def suite_sha256(suite: Suite) -> str:
    fields = {k: v for k, v in plain(suite).items() if k not in UNDECIDING}
    return _sha256(json.dumps(fields, sort_keys=True).encode())


def decisions(suite: Suite) -> dict[str, Any]:
    return {"suite_sha256": suite_sha256(suite), "mujoco": mujoco.__version__,
            "checkpoints": {name: file_sha256(path)
                            for name, path in deciding_files().items()}}


def refuse_changes(run_dir: Path, recorded: dict[str, Any] | None, now: dict[str, Any]) -> None:
    """Refuse to resume ``run_dir`` when what decides its episodes is not what it was."""
    fix = "start a new run, or restore what it was made with"
    if not isinstance(recorded, dict):
        raise ConfigError(f"{run_dir}/run.json records none of what decides its episodes "
                          f"({KEY}: suite hash, checkpoints, MuJoCo): made by an older dfgrasp or "
                          f"edited, so a resume could mix rows of two setups; start a new run")
    changed = []
    if recorded.get("suite_sha256") != now["suite_sha256"]:
        changed.append("the suite in run.json is not the one the run started with (edited?)")
    if recorded.get("mujoco") != now["mujoco"]:
        changed.append(f"MuJoCo {recorded.get('mujoco')} before, {now['mujoco']} now")
    old = recorded.get("checkpoints") if isinstance(recorded.get("checkpoints"), dict) else {}
    for name, sha in now["checkpoints"].items():
        if old.get(name) != sha:
            changed.append(f"the {name} checkpoint: {str(old.get(name))[:12]} before, "
                           f"{sha[:12]} now")
    if changed:
        raise ConfigError(f"cannot resume {run_dir}: {'; '.join(changed)}. Its rows were made "
                          f"under the recorded setup and new ones would not be; {fix}")
