"""05 · The service by REST: submit a DWA evaluation and follow it to the end.

Start the stack first (`make up` or `cenav-cli up`), then run:
    .venv/bin/python examples/05_service.py [http://127.0.0.1:8765]
"""

import sys
import time

import httpx

server = sys.argv[1] if len(sys.argv) > 1 else "http://127.0.0.1:8765"
with httpx.Client(base_url=server, timeout=10) as client:
    job = client.post("/api/jobs", json={"kind": "evaluate", "spec": {"robot": "go2", "policy": "dwa", "suite": "smoke"}})
    job.raise_for_status()
    job_id = job.json()["id"]
    print("submitted", job_id)
    while (state := client.get(f"/api/jobs/{job_id}").json())["state"] not in ("succeeded", "failed", "cancelled"):
        print(f"  {state['state']:9s} {100 * state['progress']:5.1f}% {state['message']}")
        time.sleep(2)
    print("final:", state["state"], state["metrics"])
