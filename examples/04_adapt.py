"""04 · Stage 2 in miniature: a few guided-PPO iterations of the refiner for Go2.

Run: .venv/bin/python examples/04_adapt.py EXPERT.pt   (about twenty seconds with 64 envs;
the real thing is `cenav-cli adapt --robot go2 --expert runs/quick/velflow --minutes 30`)
"""

import sys
import tempfile
from pathlib import Path

from cenav.rl.adapt import AdaptConfig, adapt

expert = sys.argv[1] if len(sys.argv) > 1 else None
variant = "cenav" if expert else "pure-rl"
config = AdaptConfig(robot="go2", variant=variant, expert=expert, iterations=3, num_envs=64,
                     validation_suite="smoke", validation_every=0)
result = adapt(config, Path(tempfile.mkdtemp()) / "adapt")
print(f"{variant}: {result.iterations} iterations, ETT {result.ett_s:.1f} s, checkpoint {result.checkpoint}")
print({k: round(v, 3) for k, v in result.metrics.items()})
