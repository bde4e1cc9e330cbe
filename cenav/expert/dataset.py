"""Expert dataset: sharded, memory-mappable state-action pairs with a manifest (docs/DESIGN.md §3).

Layout of a dataset folder:
    manifest.json            format version, generation parameters, per-shard counts/seeds/sha256
    shard_00000/scan.npy     (N, 144) float16 ray distances [m]
    shard_00000/state.npy    (N, 7)   float32 body-frame state
    shard_00000/action.npy   (M, 3)   float32 kept DWA candidates (vx, vy, vyaw)
    shard_00000/action_state.npy (M,) int32: the state row (within the shard) each action belongs to
One state carries several actions (every candidate with Score >= 0.9 Score_max, paper §3.3.1).
Shards are written to a temporary folder and renamed, then the manifest is replaced, so a
killed generation resumes at the next shard.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cenav import vocabulary
from cenav.errors import ConfigError
from cenav.models.expert import ExpertBatch
from cenav.sim.observation import NUM_RAYS, STATE_DIM

__all__ = [
    "FORMAT_VERSION",
    "WEIGHTINGS",
    "DatasetWriter",
    "ShardArrays",
    "ShardInfo",
    "ShardedDataset",
]

_log = logging.getLogger(__name__)

FORMAT_VERSION = 1
MANIFEST = "manifest.json"
_FILES = ("scan", "state", "action", "action_state")
# what one epoch of `ShardedDataset.batches` visits once: every kept pair, or every state
WEIGHTINGS = vocabulary.WEIGHTINGS


@dataclass(frozen=True)
class ShardInfo:
    """One shard's manifest entry: folder name, counts, generation seed, file hashes."""

    name: str
    num_states: int
    num_pairs: int
    seed: int
    sha256: dict[str, str]


@dataclass(frozen=True)
class ShardArrays:
    """A shard's arrays (numpy, possibly memory-mapped).

    Attributes:
        scan: (N, 144) float16 [m]; state: (N, 7) float32; action: (M, 3) float32;
        action_state: (M,) int32 state row of each action.
    """

    scan: np.ndarray
    state: np.ndarray
    action: np.ndarray
    action_state: np.ndarray


def _canonical(params: dict[str, Any]) -> dict[str, Any]:
    """JSON round trip so tuples/lists and key order compare equal."""
    return json.loads(json.dumps(params, sort_keys=True, default=str))


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def _write_json_atomic(path: Path, payload: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(payload, indent=2, sort_keys=True))
    os.replace(tmp, path)


def _read_manifest(root: Path) -> dict[str, Any]:
    try:
        manifest = json.loads((root / MANIFEST).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"dataset manifest {root / MANIFEST} is unreadable: {exc}") from exc
    if manifest.get("format_version") != FORMAT_VERSION:
        raise ConfigError(
            f"dataset {root} has format version {manifest.get('format_version')!r}, "
            f"this code reads version {FORMAT_VERSION}"
        )
    return manifest


class DatasetWriter:
    """Creates, or resumes, a dataset folder for one set of generation parameters.

    An existing folder with the same `params` is resumed (its complete shards kept,
    leftover temporary shards removed); different `params` raise ConfigError unless
    `overwrite`, which deletes the old dataset.

    Args:
        root: dataset folder.
        params: generation parameters (JSON-serialisable); stored in the manifest.
        overwrite: replace an existing dataset with other parameters.
    """

    def __init__(self, root: Path | str, params: dict[str, Any], overwrite: bool = False) -> None:
        self.root = Path(root)
        self.params = _canonical(params)
        self.shards: list[ShardInfo] = []
        self.complete = False
        if (self.root / MANIFEST).exists():
            manifest = _read_manifest(self.root)
            if manifest["params"] != self.params:
                if not overwrite:
                    raise ConfigError(
                        f"dataset {self.root} was generated with other parameters "
                        f"({_diff(manifest['params'], self.params)}); pass overwrite or use "
                        "another folder"
                    )
                shutil.rmtree(self.root)
            else:
                self.shards = [ShardInfo(**s) for s in manifest["shards"]]
                self.complete = bool(manifest.get("complete", False))
        self.root.mkdir(parents=True, exist_ok=True)
        self._remove_strays()
        self._write_manifest()

    @property
    def num_pairs(self) -> int:
        """State-action pairs in the complete shards."""
        return sum(s.num_pairs for s in self.shards)

    @property
    def num_states(self) -> int:
        """States in the complete shards."""
        return sum(s.num_states for s in self.shards)

    def _remove_strays(self) -> None:
        """Delete temporary or unlisted shard folders left by a killed run."""
        listed = {s.name for s in self.shards}
        for p in self.root.iterdir():
            if p.name.startswith("shard_") and p.name not in listed:
                _log.info("removing incomplete shard %s", p)
                shutil.rmtree(p) if p.is_dir() else p.unlink()

    def _write_manifest(self) -> None:
        _write_json_atomic(
            self.root / MANIFEST,
            {
                "format_version": FORMAT_VERSION,
                "params": self.params,
                "shards": [asdict(s) for s in self.shards],
                "num_states": self.num_states,
                "num_pairs": self.num_pairs,
                "complete": self.complete,
            },
        )

    def write_shard(
        self,
        scan: np.ndarray,
        state: np.ndarray,
        action: np.ndarray,
        action_state: np.ndarray,
        seed: int,
    ) -> ShardInfo:
        """Append one shard atomically: scan (N, 144), state (N, 7), action (M, 3),
        action_state (M,) in [0, N). Returns its manifest entry."""
        n, m = len(scan), len(action)
        if scan.shape != (n, NUM_RAYS) or state.shape != (n, STATE_DIM) or action.shape != (m, 3):
            raise ValueError(f"bad shard shapes {scan.shape} {state.shape} {action.shape}")
        if action_state.shape != (m,) or (m and (action_state.min() < 0 or action_state.max() >= n)):
            raise ValueError("action_state must index the shard's states")
        name = f"shard_{len(self.shards):05d}"
        tmp = self.root / f"{name}.tmp"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
        arrays = {
            "scan": scan.astype(np.float16),
            "state": state.astype(np.float32),
            "action": action.astype(np.float32),
            "action_state": action_state.astype(np.int32),
        }
        for key, arr in arrays.items():
            np.save(tmp / f"{key}.npy", np.ascontiguousarray(arr))
        sha = {key: _sha256(tmp / f"{key}.npy") for key in _FILES}
        os.replace(tmp, self.root / name)
        info = ShardInfo(name=name, num_states=n, num_pairs=m, seed=int(seed), sha256=sha)
        self.shards.append(info)
        self._write_manifest()
        return info

    def finish(self) -> None:
        """Mark the dataset complete."""
        self.complete = True
        self._write_manifest()


def _diff(old: dict[str, Any], new: dict[str, Any]) -> str:
    keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    return ", ".join(f"{k}: {old.get(k)!r} -> {new.get(k)!r}" for k in keys[:4]) or "?"


class ShardedDataset:
    """Reader of a dataset folder; streams shuffled mini-batches without loading it all.

    Args:
        root: dataset folder with a manifest.
        verify: check each shard's sha256 against the manifest (reads every byte once).

    Raises ConfigError for a missing/unreadable manifest, a missing, empty or corrupt shard.
    """

    def __init__(self, root: Path | str, verify: bool = True) -> None:
        self.root = Path(root)
        if not (self.root / MANIFEST).exists():
            raise ConfigError(f"{self.root} is not an expert dataset (no {MANIFEST})")
        manifest = _read_manifest(self.root)
        self.params: dict[str, Any] = manifest["params"]
        self.complete = bool(manifest.get("complete", False))
        self.shards = [ShardInfo(**s) for s in manifest["shards"]]
        if not self.shards:
            raise ConfigError(f"dataset {self.root} has no shards")
        for i, info in enumerate(self.shards):
            self._check(i, info, verify)
        self._kept_index: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    @property
    def num_pairs(self) -> int:
        """State-action pairs over all shards."""
        return sum(s.num_pairs for s in self.shards)

    @property
    def num_states(self) -> int:
        """States over all shards."""
        return sum(s.num_states for s in self.shards)

    @property
    def checksum(self) -> str:
        """sha256 hex of the dataset: its generation parameters and every shard's array
        checksums, in shard order (the manifest's content, not its formatting)."""
        shards = [{"name": s.name, "sha256": s.sha256} for s in self.shards]
        blob = json.dumps({"params": _canonical(self.params), "shards": shards}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    def _check(self, i: int, info: ShardInfo, verify: bool) -> None:
        folder = self.root / info.name
        if info.num_states == 0 or info.num_pairs == 0:
            raise ConfigError(f"dataset shard {folder} is empty")
        for key in _FILES:
            path = folder / f"{key}.npy"
            if not path.is_file():
                raise ConfigError(f"dataset shard {folder} is missing {path.name}")
            if verify and _sha256(path) != info.sha256.get(key):
                raise ConfigError(f"dataset shard file {path} is corrupt (sha256 mismatch)")
        arrays = self.shard(i)
        shapes = (arrays.scan.shape, arrays.state.shape, arrays.action.shape, arrays.action_state.shape)
        expected = (
            (info.num_states, NUM_RAYS), (info.num_states, STATE_DIM), (info.num_pairs, 3),
            (info.num_pairs,),
        )
        if shapes != expected:
            raise ConfigError(f"dataset shard {folder} is corrupt: shapes {shapes} != {expected}")

    def shard(self, i: int) -> ShardArrays:
        """Memory-mapped arrays of shard i."""
        folder = self.root / self.shards[i].name
        try:
            return ShardArrays(
                *(np.load(folder / f"{key}.npy", mmap_mode="r") for key in _FILES)
            )
        except (OSError, ValueError) as exc:
            raise ConfigError(f"dataset shard {folder} is corrupt: {exc}") from exc

    def pairs(self, i: int, rows: np.ndarray) -> ExpertBatch:
        """Pairs `rows` (B,) of shard i as an ExpertBatch of float tensors (scan float16)."""
        a = self.shard(i)
        rows = np.sort(rows)
        states = a.action_state[rows]
        return ExpertBatch(
            scan=torch.from_numpy(np.asarray(a.scan[states])),
            state=torch.from_numpy(np.asarray(a.state[states])),
            action=torch.from_numpy(np.asarray(a.action[rows])),
        )

    def kept_index(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Shard i's pairs grouped by state: (order (M,), start (N,), count (N,)), all int64,
        M pairs and N states, so that the kept pairs of state s are rows
        order[start[s] : start[s] + count[s]]. Cached per shard."""
        if i not in self._kept_index:
            owner = np.asarray(self.shard(i).action_state)
            count = np.bincount(owner, minlength=self.shards[i].num_states)
            start = np.concatenate([[0], np.cumsum(count)[:-1]])
            self._kept_index[i] = (np.argsort(owner, kind="stable"), start, count)
        return self._kept_index[i]

    def draw_kept(self, group: Sequence[int], owner: np.ndarray, states: np.ndarray,
                  rng: np.random.Generator) -> np.ndarray:
        """(B,) int64 pair rows: for each state row states[b] (B,) of shard group[owner[b]]
        (owner (B,)), one of its kept pairs drawn uniformly: start + floor(U count), U ~ U[0, 1)."""
        rows = np.empty_like(states)
        for k in np.unique(owner):
            order, start, count = self.kept_index(group[k])
            s = states[owner == k]
            rows[owner == k] = order[start[s] + (rng.random(len(s)) * count[s]).astype(np.int64)]
        return rows

    def batches(
        self,
        batch_size: int,
        seed: int,
        shards: Sequence[int] | None = None,
        mix: int = 4,
        drop_last: bool = True,
        weighting: str = "pairs",
    ) -> Iterator[ExpertBatch]:
        """One epoch of shuffled (scan, state, action) mini-batches over `shards` (all if None).

        Shards are visited in random order, `mix` at a time; the rows of those shards are
        permuted together, so a batch mixes worlds of several shards. Only the rows of one
        batch are read from the memory maps.

        `weighting` says what one epoch visits once (see `WEIGHTINGS`):
            "pairs":  every kept pair. A state weighs as many times as DWA kept commands
                      there: sum_s sum_{a in kept(s)} log p(a|s)
                      = sum_s K_s E_{a ~ kept(s)} log p(a|s), K_s = |kept(s)|.
            "states": every state that has a kept command, with one of them drawn uniformly:
                      sum_s E_{a ~ kept(s)} log p(a|s), each visited state once
                      (docs/DESIGN.md §3 "Per-state weighting").
        """
        if weighting not in WEIGHTINGS:
            raise ConfigError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
        rng = np.random.default_rng(seed)
        order = list(shards if shards is not None else range(len(self.shards)))
        order = [order[j] for j in rng.permutation(len(order))]
        for g in range(0, len(order), mix):
            group = order[g : g + mix]
            if weighting == "pairs":
                units = [np.arange(self.shards[i].num_pairs) for i in group]
            else:
                units = [np.nonzero(self.kept_index(i)[2])[0] for i in group]
            owner = np.repeat(np.arange(len(group)), [len(u) for u in units])
            local = np.concatenate(units)
            perm = rng.permutation(len(owner))
            owner, local = owner[perm], local[perm]
            stop = len(perm) - (len(perm) % batch_size if drop_last else 0)
            for b in range(0, stop, batch_size):
                o, r = owner[b : b + batch_size], local[b : b + batch_size]
                if weighting == "states":
                    r = self.draw_kept(group, o, r, rng)
                parts = [self.pairs(group[k], r[o == k]) for k in range(len(group)) if (o == k).any()]
                yield ExpertBatch(
                    scan=torch.cat([p.scan for p in parts]),
                    state=torch.cat([p.state for p in parts]),
                    action=torch.cat([p.action for p in parts]),
                )
