"""02 · The DWA expert: one planning step keeps every near-best candidate; evaluate DWA.

Run: .venv/bin/python examples/02_dwa.py   (a few seconds)
"""

from cenav.eval.policies import build_policy
from cenav.eval.runner import evaluate
from cenav.expert.dwa import DWAParams

params = DWAParams()
print(f"DWA: {params.num_candidates} candidates x {params.num_steps} steps, keep Score >= {1 - params.delta:.1f} Score_max")

# The smoke suite: 4 start-goal pairs in a 20 m forest with 100 boxes.
report = evaluate(build_policy("dwa", "go2"), "go2", "smoke")
print("outcomes:", report.outcome.tolist(), "(1 success, 2 collision, 3 timeout)")
print("metrics:", {k: round(v, 3) for k, v in report.metrics.items()})
