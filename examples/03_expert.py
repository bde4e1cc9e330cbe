"""03 · Stage 1 in miniature: generate a tiny DWA dataset, train VelFlow, look at its modes.

Run: .venv/bin/python examples/03_expert.py   (about ten seconds; the real thing is
`cenav-cli pretrain --preset quick`)
"""

import tempfile
from pathlib import Path

from cenav.expert.modes import decision_point_modes
from cenav.expert.pretrain import PretrainConfig, pretrain
from cenav.models.checkpoint import load_expert

out = Path(tempfile.mkdtemp()) / "tiny"
result = pretrain(PretrainConfig(preset="tiny", expert="velflow", steps=30, batch_size=128), out)
print("trained VelFlow:", result.checkpoint, {k: round(v, 3) for k, v in result.metrics.items() if "nll" in k})
report = decision_point_modes(load_expert(result.checkpoint), n=256, seed=0)
print("decision point clusters (a tiny model is not expected to be bimodal yet):")
for cluster in report.clusters:
    print("  ", cluster)
