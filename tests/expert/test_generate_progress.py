"""Dataset generation reports honest progress: a shard's own pairs, the running total, the targets."""

from __future__ import annotations

import re
from pathlib import Path

from cenav.expert.generate import PRESETS, generate_dataset
from cenav.reporting import NullReporter


class Recorder(NullReporter):
    """Keeps every progress call (fraction, message)."""

    def __init__(self) -> None:
        self.calls: list[tuple[float, str]] = []

    def progress(self, fraction: float, message: str = "") -> None:
        self.calls.append((fraction, message))


def test_each_shard_message_counts_that_shard_and_the_total(tmp_path: Path) -> None:
    preset = PRESETS["tiny"]
    rec = Recorder()
    dataset, _ = generate_dataset(preset, tmp_path / "dataset", seed=0, reporter=rec)
    pat = re.compile(r"dataset shard (\d+): (\d+) pairs; (\d+) pairs in (\d+) shards "
                     r"\(target (\d+) pairs, >= (\d+) shards")
    parsed = [tuple(int(g) for g in pat.match(m).groups()) for _, m in rec.calls]  # type: ignore[union-attr]
    assert len(parsed) >= preset.min_shards
    total = 0
    for k, (shard, own, running, shards, target, min_shards) in enumerate(parsed, start=1):
        total += own
        assert own == dataset.shards[k - 1].num_pairs  # the shard's own pairs, not the total
        assert (shard, shards, running) == (k, k, total)  # the total is the sum of the shards' own pairs
        assert (target, min_shards) == (preset.num_pairs, preset.min_shards)
    assert total == dataset.num_pairs
    fractions = [f for f, _ in rec.calls]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    assert all(f < 1.0 for f in fractions[:-1])  # not "done" while a shard is still missing
