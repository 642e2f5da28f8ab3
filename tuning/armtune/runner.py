"""Many trials at once: a local process pool (the default) or Ray tasks.

Both run the very same function on the very same spec (armtune.trial), and a
trial's result depends only on its spec, so the rows are the same whichever
runner ran them (tests/tuning/test_sweep.py compares them).

Local pool: concurrent.futures.ProcessPoolExecutor, as many workers as cores
by default; each worker is a fresh interpreter (spawn) whose initializer
moves it into a private network namespace of its own (armproto.netns), so
every worker has its own isolated bus, and inside it every trial gets a
multicast group and port of its own besides.

Ray (--ray ADDRESS, or --ray local for a one-machine Ray of this process):
each trial is one Ray task that starts `python -m armtune.trial`, which enters
its own namespace and brings up its own firmware and plant (a Ray worker has
threads and cannot move into a namespace itself). Ray schedules; nothing here
does. A local Ray binds to 127.0.0.1 only and sends no usage statistics.
On a cluster every node needs this checkout built (`make`) and installed at
the same path (or ARMHIL_ROOT pointing at one).

A trial that crashes, times out or whose worker dies comes back as a failed
result with its reason, in its place: nothing is dropped.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

from armproto import ArmhilError

from .trial import failed_result

Progress = Callable[[int, dict], None]   # (index of the spec, its result)


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _worker_init() -> None:
    from armproto import netns

    netns.enter()
    import sim_bridge.plant  # noqa: F401  (pybullet, once per worker)


def _pool_trial(spec: dict) -> dict:
    from .trial import TrialError, run_trial

    try:
        return run_trial(spec)
    except TrialError as e:
        return failed_result(spec, str(e), "spec")
    except ArmhilError as e:
        return failed_result(spec, str(e))
    except Exception as e:     # a crash is a failed trial with its reason
        return failed_result(spec, f"internal error: {type(e).__name__}: {e}")


def _executor(workers: int) -> ProcessPoolExecutor:
    import multiprocessing

    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init)


class LocalPool:
    """A local pool kept open for many run_local calls (armctl tune asks for
    dozens of small batches): each worker starts once (a fresh interpreter,
    its namespace, pybullet) instead of once per batch. A worker runs one
    trial after another either way, and a result depends only on its spec.
    A pool whose worker died is replaced at the next call."""

    def __init__(self, workers: int | None = None):
        self.workers = max(1, workers or default_workers())
        self._ex: ProcessPoolExecutor | None = None

    def executor(self) -> ProcessPoolExecutor:
        if self._ex is None:
            self._ex = _executor(self.workers)
        return self._ex

    def broken(self) -> None:
        if self._ex is not None:
            self._ex.shutdown(wait=False, cancel_futures=True)
            self._ex = None

    def close(self) -> None:
        if self._ex is not None:
            self._ex.shutdown(wait=True)
            self._ex = None

    def __enter__(self) -> "LocalPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def run_local(specs: list[dict], workers: int | None = None,
              progress: Progress | None = None, pool: LocalPool | None = None) -> list[dict]:
    """Results in the order of specs, from a pool of `workers` processes
    (or the open LocalPool `pool`)."""
    results: list[dict | None] = [None] * len(specs)
    ex = pool.executor() if pool else _executor(max(1, min(workers or default_workers(), len(specs) or 1)))
    died = False
    try:
        futures = {ex.submit(_pool_trial, s): k for k, s in enumerate(specs)}
        for fut in as_completed(futures):
            k = futures[fut]
            try:
                results[k] = fut.result()
            except BrokenProcessPool as e:
                died = True
                results[k] = failed_result(specs[k], f"pool worker died: {e or 'no reason given'}")
            except Exception as e:
                results[k] = failed_result(specs[k], f"worker error: {type(e).__name__}: {e}")
            if progress:
                progress(k, results[k])
    finally:
        if not pool:
            ex.shutdown(wait=True)
        elif died:
            pool.broken()
    return results  # type: ignore[return-value]


def _ray_trial(spec: dict) -> dict:
    from .trial import run_isolated

    return run_isolated(spec)


def run_ray(specs: list[dict], address: str, workers: int | None = None,
            progress: Progress | None = None) -> list[dict]:
    """Results in the order of specs, each trial one Ray task. address:
    "local" (a Ray of this process, on 127.0.0.1) or a cluster's address."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        import ray
    except ImportError as e:
        raise ArmhilError(f"Ray is not installed ({e}): pip install 'ray' (see pyproject.toml)") from None
    if not ray.is_initialized():
        # once per process (armctl tune asks for many batches), shut down at exit
        import atexit
        try:
            if address == "local":
                ray.init(address="local", num_cpus=workers or default_workers(),
                         include_dashboard=False, _node_ip_address="127.0.0.1",
                         log_to_driver=False, configure_logging=False)
            else:
                ray.init(address=address, log_to_driver=False, configure_logging=False)
        except Exception as e:
            raise ArmhilError(f"cannot start or join Ray at {address!r}: {e}") from None
        atexit.register(ray.shutdown)
    task = ray.remote(num_cpus=1, max_retries=0)(_ray_trial)
    refs = [task.remote(s) for s in specs]
    index = {ref: k for k, ref in enumerate(refs)}
    results: list[dict | None] = [None] * len(specs)
    pending = list(refs)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            k = index[ref]
            try:
                results[k] = ray.get(ref)
            except Exception as e:
                results[k] = failed_result(specs[k], f"Ray task failed: {type(e).__name__}: {e}")
            if progress:
                progress(k, results[k])
    return results  # type: ignore[return-value]


def run_trials(specs: list[dict], *, workers: int | None = None, ray: str | None = None,
               progress: Progress | None = None, pool: LocalPool | None = None) -> list[dict]:
    """The results of specs, in order: Ray tasks with `ray` (an address or
    "local"), else the local process pool (`pool`, if one is open)."""
    if not specs:
        return []
    if ray:
        return run_ray(specs, ray, workers, progress)
    return run_local(specs, workers, progress, pool)
