"""The local cluster's worker processes: Dask's heap trimming and profiler are off."""

from __future__ import annotations

import os

from sbw_design.campaign.execute import ExecOptions, _client


def _worker_settings() -> tuple[str | None, bool]:
    import dask
    import distributed  # noqa: F401 - loads Dask's distributed configuration

    return (os.environ.get("MALLOC_TRIM_THRESHOLD_"),
            bool(dask.config.get("distributed.worker.profile.enabled")))


def test_local_workers_keep_glibc_heap_trimming_and_run_no_profiler(monkeypatch):
    import dask
    import distributed  # noqa: F401

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    # Dask's own defaults, which a plain LocalCluster would hand its workers
    assert dask.config.get("distributed.nanny.pre-spawn-environ")["MALLOC_TRIM_THRESHOLD_"]
    assert dask.config.get("distributed.worker.profile.enabled") is True
    with _client(ExecOptions(workers=1)) as (client, threads):
        got = list(client.run(_worker_settings).values())
    assert threads == 1 and got == [(None, False)]
    assert "MALLOC_TRIM_THRESHOLD_" not in os.environ  # nor set in this process
