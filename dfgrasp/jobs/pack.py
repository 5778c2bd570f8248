"""Instance folders as bytes: how an instance travels between this process and a worker that
may not share its disk (a Ray node), and how a generated instance comes back from a worker."""

from __future__ import annotations

import hashlib
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class InstancePack:
    """An instance folder's files by name, and the digest of their contents: how an instance
    travels between this process and a worker that may not share its disk."""

    produce: str
    name: str
    files: dict[str, bytes]
    digest: str

    def write(self, root: Path, replace: bool = True) -> Path:
        """The pack as ``root/<produce>/<name>``, atomically (written aside, then renamed): a
        reader never sees half an instance. A folder already there is replaced, or with
        ``replace=False`` kept (another process of this node unpacked the same digest)."""
        target = Path(root) / self.produce / self.name
        target.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{self.name}-", dir=target.parent))
        try:
            for name, data in self.files.items():
                (staging / name).write_bytes(data)
        except BaseException:  # a full disk, Ctrl-C: no half instance is left behind
            shutil.rmtree(staging, ignore_errors=True)
            raise
        old = None
        if replace and target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{self.name}-old-", dir=target.parent))
            target.rename(old / self.name)
        try:
            staging.rename(target)
        except OSError:
            shutil.rmtree(staging, ignore_errors=True)
            if replace:
                raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return target


def pack_instance(directory: Path) -> InstancePack:
    directory = Path(directory)
    files = {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}
    h = hashlib.sha256()
    for name, data in files.items():
        h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return InstancePack(directory.parent.name, directory.name, files, h.hexdigest()[:24])


