"""Would `torch.compile` speed up the PPO update? The refiner's minibatch step, eager against compiled.

Times forward + backward of one 6,144-sample PPO minibatch through go2's `ActorCritic`
(encoder, v_ref concatenation, Beta actor and critic; the loss −mean log π + mean V² −
0.01 mean H, the update's terms without the clipping, which is elementwise), eager and
under `torch.compile`, alternating, and reports the medians, the compile time and the
largest relative gradient difference (docs/DESIGN.md §5). Run it on an idle machine:

    .venv/bin/python benchmarks/update_compile.py --threads 2 --out results/bench/update_compile.json
"""

from __future__ import annotations

import time
from collections.abc import Callable

import torch
from timing import MINIBATCH, median_ms, parse_args, write_report  # a sibling module

from cenav.embodiments.controller import make_plant
from cenav.rl.refiner import ActorCritic
from cenav.sim.observation import NUM_RAYS, SCAN_RANGE, STATE_DIM


def main() -> None:
    a = parse_args(__doc__, repeats=8)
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

    def step(fn: Callable[[], torch.Tensor]) -> list[torch.Tensor]:
        model.zero_grad(set_to_none=True)
        fn().backward()
        return [p.grad.clone() for p in model.parameters() if p.grad is not None]

    t0 = time.perf_counter()
    grads_compiled = step(compiled)
    compile_s = time.perf_counter() - t0
    grads_eager = step(loss)
    rel = max(float((g - h).abs().max() / (g.abs().max() + 1e-12)) for g, h in zip(grads_eager, grads_compiled, strict=True))
    ms = median_ms({"eager": lambda: step(loss), "compiled": lambda: step(compiled)}, a.repeats)
    print(f"forward+backward at {MINIBATCH}: eager {ms['eager']:.1f} ms, compiled {ms['compiled']:.1f} ms "
          f"(first compiled call {compile_s:.1f} s; largest relative gradient difference {rel:.1e})")
    write_report(a, "update_compile.py", {f"forward+backward at {MINIBATCH} [ms]": ms, "first_compiled_call_s": compile_s,
                                          "max_relative_grad_difference": rel})


if __name__ == "__main__":
    main()
