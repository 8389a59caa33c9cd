"""Run shards as Ray tasks: an existing cluster (RAY_ADDRESS) or a local instance on 127.0.0.1.

Ray retries a task whose worker dies (max_retries) and recycles workers (max_calls) to bound the
memory PyBullet and SAPIEN leak over long runs. Ray is an optional extra: `pip install ray==2.60.0`.
"""

from __future__ import annotations

import os


def run_with_ray(jobs: list, workers: int, on_result) -> None:
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs the optional Ray extra: .venv/bin/pip install ray==2.60.0 "
                         "(or use --backend local)") from None
    from randomization.factory import run_shard
    started = False
    if not ray.is_initialized():
        address = os.environ.get("RAY_ADDRESS")
        if address:
            ray.init(address=address)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, _node_ip_address="127.0.0.1")
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=3, max_calls=4)(run_shard)
        pending = [remote.remote(*j) for j in jobs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                on_result(ray.get(ref))
    finally:
        if started:
            ray.shutdown()
