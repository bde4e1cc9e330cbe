"""Would `torch.compile` speed up the PPO update? The refiner's minibatch step, eager against compiled.

Times forward + backward of one 6,144-sample PPO minibatch through go2's `ActorCritic`
(encoder, v_ref concatenation, Beta actor and critic; the loss −mean log π + mean V² −
0.01 mean H, the update's terms without the clipping, which is elementwise), eager and
under `torch.compile`, alternating, and reports the medians, the compile time and the
largest relative gradient difference (docs/DESIGN.md §5). Run it on an idle machine:

    .venv/bin/python benchmarks/update_compile.py --threads 2 --out results/bench/update_compile.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import torch
from encoder_layout import MINIBATCH, _median_ms  # benchmarks/ is the script's directory

from cenav.embodiments.controller import make_plant
from cenav.models.precision import native_bf16
from cenav.results.provenance import cpu_model
from cenav.rl.refiner import ActorCritic
from cenav.sim.observation import NUM_RAYS, SCAN_RANGE, STATE_DIM


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    ap.add_argument("--repeats", type=int, default=8, help="timed steps of each")
    ap.add_argument("--out", type=Path, default=None, help="write the JSON report here")
    a = ap.parse_args()
    if a.threads < 1 or a.repeats < 1:
        ap.error("--threads and --repeats must be >= 1")
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    model = ActorCritic(make_plant("go2", 1, device="cpu", seed=0).limits)
    scan = torch.rand(MINIBATCH, NUM_RAYS) * SCAN_RANGE  # (B, 144) [m]
    state = torch.randn(MINIBATCH, STATE_DIM)  # (B, 7)
    v_ref = 0.5 * torch.randn(MINIBATCH, 3)  # (B, 3) [m/s, m/s, rad/s]
    v_norm = torch.rand(MINIBATCH, 3).clamp(0.01, 0.99)  # (B, 3) in (0, 1)

    def loss() -> torch.Tensor:
        guided = model.guided_state(scan, state, v_ref)
        dist = model.distribution_from(guided)
        value = model.value_from(guided)
        return (-model.log_prob(dist, v_norm).mean() + value.square().mean()
                - 0.01 * model.entropy(dist).mean())

    compiled = torch.compile(loss)

    def step(fn: object) -> list[torch.Tensor]:
        model.zero_grad(set_to_none=True)
        fn().backward()  # type: ignore[operator]
        return [p.grad.clone() for p in model.parameters() if p.grad is not None]

    t0 = time.perf_counter()
    grads_compiled = step(compiled)
    compile_s = time.perf_counter() - t0
    grads_eager = step(loss)
    rel = max(float((g - h).abs().max() / (g.abs().max() + 1e-12)) for g, h in zip(grads_eager, grads_compiled, strict=True))
    ms = _median_ms({"eager": lambda: step(loss), "compiled": lambda: step(compiled)}, a.repeats)
    print(f"forward+backward at {MINIBATCH}: eager {ms['eager']:.1f} ms, compiled {ms['compiled']:.1f} ms "
          f"(first compiled call {compile_s:.1f} s; largest relative gradient difference {rel:.1e})")
    report = {
        "command": f"benchmarks/update_compile.py --threads {a.threads} --repeats {a.repeats}",
        "machine": {"cpus": os.cpu_count(), "cpu": cpu_model(), "native_bf16": native_bf16(),
                    "torch": torch.__version__, "platform": platform.platform()},
        "threads": a.threads,
        f"forward+backward at {MINIBATCH} [ms]": ms,
        "first_compiled_call_s": compile_s,
        "max_relative_grad_difference": rel,
        "load_average_at_end": os.getloadavg(),
    }
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
