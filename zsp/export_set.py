"""An export is one set: written aside, moved into place as a whole, with a manifest of what we wrote.

Every file of a run is first written into a staging folder inside the output folder (same file
system, so each move is an atomic rename); only when all of them exist are they moved into place.
A manifest (``.zsp-export-<key>.json``, ``key`` naming the scenario and format) lists the files
the run wrote, each with the drone it is of; the next run of the same key removes the files of the
previous manifest that it does not write again (a drone that now fails leaves no stale mission looking
current) and never touches a file no manifest lists. A run for some drones only (``only``: ``zsp export
--drone``) answers for their files alone: the other drones' stay, and stay listed.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Collection
from pathlib import Path

from missions._files import write_atomically

__all__ = ["ExportSet", "manifest_path"]


def manifest_path(out: Path, key: str) -> Path:
    """Where the manifest of ``key``'s exports into ``out`` lives."""
    return out / f".zsp-export-{re.sub(r'[^A-Za-z0-9._-]+', '_', key) or 'export'}.json"


class ExportSet:
    """``with ExportSet(out, key) as files: files.write(name, writer)``; moved into place on success."""

    def __init__(self, out: Path, key: str, only: Collection[str] | None = None) -> None:
        self.out, self.key = Path(out), key
        self.only = None if only is None else frozenset(only)
        self.names: list[str] = []
        self.owners: dict[str, str] = {}
        self._staging: Path | None = None

    def __enter__(self) -> ExportSet:
        self.out.mkdir(parents=True, exist_ok=True)
        self._staging = Path(tempfile.mkdtemp(prefix=".zsp-staging-", dir=self.out))
        return self

    def write(self, name: str, writer: Callable[[Path], object], owner: str | None = None) -> Path:
        """Let ``writer(path)`` write the file ``name`` (of drone ``owner``) aside; returns its final path."""
        if name in self.names or Path(name).name != name:
            raise ValueError(f"export file name {name!r} is not a new plain file name")
        writer(self._staging / name)
        self.names.append(name)
        if owner is not None:
            self.owners[name] = owner
        return self.out / name

    @property
    def staging(self) -> Path:
        """The folder the set is written into before it moves (for writers that pick their own names)."""
        return self._staging

    def adopt(self, path: Path) -> Path:
        """Take a file some writer put into :attr:`staging` into the set; returns its final path."""
        return self.write(Path(path).name, lambda staged: None)

    def __exit__(self, kind, value, traceback) -> None:
        try:
            if kind is None:
                self._commit()
        finally:
            shutil.rmtree(self._staging, ignore_errors=True)

    def _commit(self) -> None:
        manifest = manifest_path(self.out, self.key)
        previous, owners = _listed(manifest)
        for name in self.names:
            staged, target = self._staging / name, self.out / name
            with contextlib.suppress(FileNotFoundError):  # a replaced file keeps its permissions
                os.chmod(staged, target.stat().st_mode & 0o7777)
            os.replace(staged, target)
        gone = [name for name in previous if name not in self.names]
        kept = [] if self.only is None else [name for name in gone if owners.get(name) not in self.only]
        for name in sorted(set(gone) - set(kept)):
            (self.out / name).unlink(missing_ok=True)
        listed = self.names + kept
        owned = {name: owner for name, owner in {**owners, **self.owners}.items() if name in listed}
        write_atomically(manifest, json.dumps({"key": self.key, "files": listed, "owners": owned}, indent=1) + "\n")


def _listed(manifest: Path) -> tuple[list[str], dict[str, str]]:
    """The plain file names an earlier manifest lists and the drone each is of (nothing when it is missing
    or unreadable; an older manifest names no drones)."""
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
        files, owners = data.get("files", []), data.get("owners", {})
    except (OSError, ValueError, AttributeError):
        return [], {}
    names = [name for name in files if isinstance(name, str) and name and Path(name).name == name
             and name not in (".", "..")]
    owners = owners if isinstance(owners, dict) else {}
    return names, {name: str(owner) for name, owner in owners.items() if name in names}
