"""Run shards as Ray tasks: an existing cluster (RAY_ADDRESS) or a local instance on 127.0.0.1.

Ray retries a task whose worker dies (max_retries) and recycles workers (max_calls) to bound the
memory PyBullet and SAPIEN leak over long runs. Ray is an optional extra: `pip install ray==2.60.0`.
"""

from __future__ import annotations

import os


def _import_roots() -> list[str]:
    """Where tacsim's top-level packages live, so local Ray workers import the same code."""
    from pathlib import Path

    import randomization
    return [str(Path(randomization.__file__).resolve().parents[1])]


def run_with_ray(jobs: list, workers: int, on_result, fn) -> None:
    """Run fn(*job) for every job as a Ray task (the factory's run_shard, the evaluator's run_job)."""
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs the optional Ray extra: .venv/bin/pip install ray==2.60.0 "
                         "(or use --backend local)") from None
    started = False
    if not ray.is_initialized():
        address = os.environ.get("RAY_ADDRESS")
        if address:
            ray.init(address=address)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, _node_ip_address="127.0.0.1",
                     runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(_import_roots())}})
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=3, max_calls=16)(fn)
        pending = [remote.remote(*j) for j in jobs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                on_result(ray.get(ref))
    finally:
        if started:
            ray.shutdown()
