"""Hash-keyed on-disk cache of per-scene feature tensors.

Layout: ``<root>/<key>/`` where ``key`` is a hash of everything that determines the features
(feature config, source config, code versions); inside it one ``scenes/<scene_key>.pt`` per scene
and one ``manifest-<split>-<plan hash>.json`` per prepared split (written last, so a split whose
manifest exists is complete). ``config.json`` records what the key was made of.

Scenes read from files carry a *source identity* (for AV2, a hash of the size and mtime of the
scenario's parquet and map JSON, :func:`mind.data.av2.scenario_source_identity`), stored in the
scene file and in the manifest beside each cached scene and each recorded skip. A scene whose files
changed since it was cached is built again, and a recorded skip is retried once its files change;
generated scenes have the empty identity ``""``.

A scene file holds the :class:`SceneInputs` fields of one scene (batch 1, no padding) except the
RPE, which is recomputed from the stored poses on load (it is ``O(N^2)`` per scene and cheap to
recompute). Files are written atomically (temporary file + ``os.replace``) and read with
``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any, Final

import numpy as np
import torch

from mind.data.batch import SceneInputs
from mind.data.features import relative_pose_encoding
from mind.types import ScenarioKind

logger = logging.getLogger(__name__)

#: Bump when the on-disk layout of a scene file changes (part of every key).
CACHE_FORMAT_VERSION: Final[int] = 1
_STORED_FIELDS: Final[tuple[str, ...]] = tuple(f.name for f in dataclasses.fields(SceneInputs) if f.name != "rpe")
_SAFE_NAME = re.compile(r"^[A-Za-z0-9._-]+$")
#: key of the source identity in a scene file (absent for generated scenes)
_SOURCE_FIELD: Final[str] = "source_identity"
_KIND_NAMES: Final[tuple[str, ...]] = tuple(k.value for k in ScenarioKind)


def _canonical(obj: Any) -> Any:
    """JSON-able, order-independent form of configs (dataclasses, enums, paths, numpy)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"__type__": type(obj).__name__, **{f.name: _canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if isinstance(obj, Enum):
        return _canonical(obj.value)
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"cannot hash config value of type {type(obj).__name__}: {obj!r}")


def config_hash(obj: Any, length: int = 16) -> str:
    """Stable hex digest of a config tree (dataclasses, mappings, sequences, scalars)."""
    text = json.dumps(_canonical(obj), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


@dataclass(frozen=True)
class CacheEntry:
    """One cached scene: its key (file stem), scenario kind name and source identity
    (``""`` for generated scenes)."""

    scene_key: str
    kind: str
    source: str = ""


@dataclass(frozen=True)
class SkippedScene:
    """A scene of a split that could not be loaded or featurised.

    Attributes:
        scene_key: the scene's key (AV2 scenario id, or ``synthetic-<kind>-<seed>``).
        source: source identity of its files when it failed (``""`` for generated scenes).
        reason: the error, naming the file and the problem.
    """

    scene_key: str
    source: str
    reason: str


@dataclass(frozen=True)
class Manifest:
    """A prepared split: its cached scenes and its skipped scenes, in plan order."""

    entries: tuple[CacheEntry, ...]
    skipped: tuple[SkippedScene, ...] = ()
    info: Mapping[str, Any] = dataclasses.field(default_factory=dict)


class FeatureCache:
    """Per-scene feature files under ``root / key``.

    Args:
        root: cache root folder (created on first write).
        key: hash naming this feature/source configuration (see :func:`config_hash`).
        description: what the key was made of; written to ``config.json`` for people.
    """

    def __init__(self, root: Path | str, key: str, description: Mapping[str, Any] | None = None) -> None:
        if not _SAFE_NAME.match(key):
            raise ValueError(f"cache key {key!r} must match {_SAFE_NAME.pattern}")
        self.root = Path(root)
        self.key = key
        self.dir = self.root / key
        self.description = dict(description or {})

    def scene_path(self, scene_key: str) -> Path:
        if not _SAFE_NAME.match(scene_key):
            raise ValueError(f"scene key {scene_key!r} must match {_SAFE_NAME.pattern}")
        return self.dir / "scenes" / f"{scene_key}.pt"

    def has(self, scene_key: str) -> bool:
        return self.scene_path(scene_key).is_file()

    def save(self, scene_key: str, inputs: SceneInputs, source: str = "") -> Path:
        """Store one scene (``inputs.batch_size == 1``) atomically, with the source identity of
        the files it was built from (``""``: generated, not stored)."""
        if inputs.batch_size != 1:
            raise ValueError(f"FeatureCache.save({scene_key!r}): expected one scene, got a batch of {inputs.batch_size}")
        path = self.scene_path(scene_key)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        payload: dict[str, Any] = {name: getattr(inputs, name).contiguous() for name in _STORED_FIELDS}
        if source:
            payload[_SOURCE_FIELD] = str(source)
        torch.save(payload, tmp)
        os.replace(tmp, path)
        if self.description and not (self.dir / "config.json").is_file():
            text = json.dumps(_canonical(self.description), indent=2, sort_keys=True)
            atomic_write_bytes(self.dir / "config.json", text.encode())
        return path

    def load(self, scene_key: str) -> SceneInputs:
        """Load one scene (batch 1) with its RPE recomputed from the stored poses.

        Raises:
            FileNotFoundError: the scene is not cached.
            ValueError: the file is unreadable or lacks fields (delete the cache folder).
        """
        data = self._read(scene_key)
        pose = torch.cat([data["agent_pose"], data["lane_pose"]], dim=1).to(torch.float64)
        mask = torch.cat([data["agent_mask"], data["lane_mask"]], dim=1)
        rpe = relative_pose_encoding(pose, mask).to(torch.float32)
        return SceneInputs(rpe=rpe, **{n: data[n] for n in _STORED_FIELDS})

    def stored_entry(self, scene_key: str) -> CacheEntry:
        """The entry of a cached scene read from its file (kind and source identity).

        Raises:
            FileNotFoundError, ValueError: as :meth:`load`.
        """
        data = self._read(scene_key)
        return CacheEntry(scene_key, _KIND_NAMES[int(data["kind"][0])], str(data.get(_SOURCE_FIELD, "")))

    def _read(self, scene_key: str) -> dict[str, Any]:
        path = self.scene_path(scene_key)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: scene {scene_key!r} is not in feature cache {self.dir}")
        try:
            data = torch.load(path, weights_only=True)
        except Exception as err:  # corrupt / truncated file: name it
            raise ValueError(f"{path}: unreadable feature cache file ({err}); delete {self.dir} to rebuild") from err
        missing = [n for n in _STORED_FIELDS if n not in data]
        if missing:
            raise ValueError(f"{path}: feature cache file lacks {missing}; delete {self.dir} to rebuild")
        return data

    # --- manifests ------------------------------------------------------------------------------
    def manifest_path(self, name: str) -> Path:
        if not _SAFE_NAME.match(name):
            raise ValueError(f"manifest name {name!r} must match {_SAFE_NAME.pattern}")
        return self.dir / f"manifest-{name}.json"

    def write_manifest(
        self,
        name: str,
        entries: Sequence[CacheEntry],
        info: Mapping[str, Any] | None = None,
        skipped: Sequence[SkippedScene] = (),
    ) -> Path:
        """Write the manifest of a prepared split: cached scenes and skipped scenes, each with
        its source identity."""
        path = self.manifest_path(name)
        payload = {
            "entries": [[e.scene_key, e.kind, e.source] for e in entries],
            "skipped": [[s.scene_key, s.source, s.reason] for s in skipped],
            "info": _canonical(dict(info or {})),
        }
        atomic_write_bytes(path, json.dumps(payload).encode())
        return path

    def read_manifest(self, name: str) -> Manifest | None:
        """The manifest of a complete split, or ``None`` if it was never prepared.

        Entries of a manifest written before source identities were recorded read with
        ``source == ""`` (so an AV2 scene among them is rebuilt), and its skips are not known.

        Raises:
            ValueError: the manifest is not valid JSON or lacks fields (names the file).
        """
        path = self.manifest_path(name)
        if not path.is_file():
            return None
        try:
            payload = json.loads(path.read_text())
            entries = tuple(
                CacheEntry(str(row[0]), str(row[1]), str(row[2]) if len(row) > 2 else "") for row in payload["entries"]
            )
            skipped = tuple(SkippedScene(str(k), str(src), str(why)) for k, src, why in payload.get("skipped", []))
            return Manifest(entries=entries, skipped=skipped, info=dict(payload.get("info") or {}))
        except (ValueError, KeyError, TypeError, IndexError, AttributeError) as err:
            raise ValueError(f"{path}: malformed cache manifest ({err}); delete it to rebuild the split") from err
