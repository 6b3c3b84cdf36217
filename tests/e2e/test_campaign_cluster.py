"""Campaigns on a real ``dask.distributed`` cluster (scheduler and workers as processes).

* the same cases give bit-identical metrics on an external cluster with 2 workers, a local
  cluster with 1 worker and in this process without Dask;
* a worker killed (SIGKILL) mid-campaign loses nothing and duplicates nothing;
* SIGINT to ``sbw-design campaign`` keeps the finished cases; the same command resumes and
  runs only the missing ones;
* the summary's replay command reproduces a stored case.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pandas as pd
import pytest

from sbw_design.campaign import store
from sbw_design.campaign.case import enumerate_cases
from sbw_design.campaign.designs import design_all
from sbw_design.campaign.runner import METRIC_COLUMNS, resources_for, run_case
from sbw_design.campaign.spec import read_spec
from sbw_design.cli.app import main

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
FAULT = ('name = "early-step"\n[[additive]]\nshape = "step"\namplitude = 0.03\nstart = 0.3\n'
         '[[effectiveness]]\nshape = "ramp"\namplitude = -0.3\nstart = 0.5\nend = 1.5\n')
UNC = ("[uncertainty]\na_variation = 0.1\nb_variation = 0.05\nfault_scale = 0.3\n"
       "fault_shift = 0.1\nnoise_sd = 1e-4\n")


def env(tmp: Path) -> dict[str, str]:
    pp = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)
    return dict(os.environ, PYTHONPATH=pp, SBW_KERNEL_CACHE=str(tmp / "kernels"),
                MPLBACKEND="Agg", COLUMNS="120", OMP_NUM_THREADS="1")


def dask_cmd(*args: str) -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    return [str(exe), *args] if exe.exists() else [sys.executable, "-m", "dask", *args]


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "sbw_design", *args]


def write_spec(tmp: Path, name: str, body: str) -> Path:
    (tmp / "early.toml").write_text(FAULT)
    p = tmp / f"{name}.toml"
    p.write_text(f'name = "{name}"\nscenario = "early.toml"\n' + body + UNC)
    return p


class Cluster:
    """A scheduler and ``n`` workers (no nanny: a killed worker stays dead)."""

    def __init__(self, tmp: Path, n: int) -> None:
        self.tmp, self.env = tmp, env(tmp)
        sf = tmp / f"scheduler-{time.time_ns()}.json"
        self.procs: list[subprocess.Popen] = []
        self.scheduler = self._spawn("scheduler", "--host", "127.0.0.1", "--port", "0",
                                     "--no-dashboard", "--scheduler-file", str(sf))
        deadline = time.monotonic() + 60
        while not sf.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.2)
        self.address = json.loads(sf.read_text())["address"]
        self.workers = [self.add_worker(f"w{i}") for i in range(n)]
        self.wait_for(n)

    def _spawn(self, *args: str) -> subprocess.Popen:
        log = open(self.tmp / f"dask-{args[0]}-{len(self.procs)}.log", "w")  # noqa: SIM115
        p = subprocess.Popen(dask_cmd(*args), env=self.env, stdout=log, stderr=log)
        self.procs.append(p)
        return p

    def add_worker(self, name: str) -> subprocess.Popen:
        return self._spawn("worker", self.address, "--nthreads", "1", "--no-nanny",
                           "--no-dashboard", "--name", name)

    def wait_for(self, n: int) -> None:
        from dask.distributed import Client

        with Client(self.address, timeout="30s") as c:
            c.wait_for_workers(n, timeout=90)

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


@contextmanager
def cluster(tmp: Path, n: int):
    c = Cluster(tmp, n)
    try:
        yield c
    finally:
        c.close()


def run(args: list[str], tmp: Path, timeout: float = 240) -> subprocess.CompletedProcess:
    r = subprocess.run(args, env=env(tmp), capture_output=True, text=True, timeout=timeout,
                       cwd=tmp)
    return r


def same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def metrics(df: pd.DataFrame) -> dict[str, tuple[float, ...]]:
    return {r["case_id"]: tuple(float(r[k]) for k in METRIC_COLUMNS) for _, r in df.iterrows()}


@pytest.fixture(scope="module")
def det(tmp_path_factory):
    """One tiny spec run on an external 2-worker cluster and on a local 1-worker cluster."""
    tmp = tmp_path_factory.mktemp("det")
    spec = write_spec(tmp, "det", 'duration = 1.0\nseeds = 3\n[grid]\ncontroller = '
                                  '["delta-mpc", "pd"]\nengine = ["python", "c"]\n')
    with cluster(tmp, 2) as c:
        ra = run(cli("campaign", str(spec), "-o", str(tmp / "A"), "--scheduler", c.address),
                 tmp)
    # the same command in this process (a LocalCluster with one worker process)
    mp = pytest.MonkeyPatch()
    for k, v in env(tmp).items():
        mp.setenv(k, v)
    try:
        rb = main(["campaign", str(spec), "-o", str(tmp / "B"), "--workers", "1",
                   "--no-summary"])
    finally:
        mp.undo()
    return tmp, spec, ra, rb


def test_same_case_same_bits_on_a_cluster_locally_and_without_dask(det):
    tmp, spec, ra, rb = det
    assert ra.returncode == 0, ra.stderr[-3000:]
    assert rb == 0
    a, b = store.read_results(tmp / "A"), store.read_results(tmp / "B")
    assert len(a) == len(b) == 12 and (a["status"] == "ok").all(), a["status"].tolist()
    ma, mb = metrics(a), metrics(b)
    assert ma.keys() == mb.keys()
    for cid in ma:
        assert all(same(x, y) for x, y in zip(ma[cid], mb[cid], strict=True)), cid
    assert a["worker"].nunique() == 2  # both cluster workers ran cases
    # and in this process, without Dask
    case = next(c for c in enumerate_cases(read_spec(spec)) if c.engine == "c")
    row = run_case(case, resources_for(case, design_all([case], tmp / "A")))
    assert all(same(float(row[k]), v) for k, v in zip(METRIC_COLUMNS, ma[case.case_id],
                                                      strict=True))


def test_summary_and_replay_of_a_worst_case(det):
    tmp, _, _, _ = det
    md = (tmp / "A" / "summary.md").read_text()
    assert (tmp / "A" / "summary.html").is_file() and (tmp / "A" / "figures" / "mae.png").is_file()
    cmd = next(line for line in md.splitlines() if "sbw-design simulate --case" in line)
    case_id = cmd.split("--case ")[1].split()[1]
    r = run(cli("simulate", "--case", str(tmp / "A"), case_id, "--json"), tmp)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    assert out["matches_stored"] is True and out["settings"]["case_id"] == case_id


def test_a_killed_worker_loses_and_duplicates_nothing(tmp_path):
    spec = write_spec(tmp_path, "kill", 'duration = 2.0\nseeds = 12\ncontroller = "delta-mpc"\n'
                                        '[grid]\nT = [0.01, 0.005]\n')
    with cluster(tmp_path, 2) as c:
        log = open(tmp_path / "campaign.log", "w")  # noqa: SIM115
        p = subprocess.Popen(cli("campaign", str(spec), "-o", str(tmp_path / "out"),
                                 "--scheduler", c.address, "--batch", "1", "--no-summary"),
                             env=env(tmp_path), stdout=log, stderr=log, cwd=tmp_path)
        deadline = time.monotonic() + 120
        while "worker thread" not in (tmp_path / "campaign.log").read_text():
            assert p.poll() is None and time.monotonic() < deadline, \
                (tmp_path / "campaign.log").read_text()
            time.sleep(0.1)
        time.sleep(2.0)
        assert p.poll() is None, "the campaign finished before the kill"
        c.workers[0].kill()  # SIGKILL: no goodbye to the scheduler
        rc = p.wait(timeout=240)
    text = (tmp_path / "campaign.log").read_text()
    assert rc == 0, text[-3000:]
    raw = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert len(raw) == 24 and raw["case_id"].is_unique
    assert (raw["status"] == "ok").all()
    assert "0 lost" in text


def test_sigint_keeps_finished_cases_and_the_same_command_resumes(tmp_path):
    spec = write_spec(tmp_path, "resume", 'duration = 1.0\nseeds = 15\ncontroller = "delta-mpc"'
                                          '\n[grid]\nT = [0.01, 0.005]\n')
    args = cli("campaign", str(spec), "-o", str(tmp_path / "out"), "--workers", "2",
               "--batch", "1", "--flush-seconds", "0.2", "--no-summary")
    # Ctrl-C as a terminal delivers it: a suite started in the background (e.g. `cmd &` from a
    # script) passes SIGINT down ignored, and Python then installs no KeyboardInterrupt
    p = subprocess.Popen(args, env=env(tmp_path), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while not store.part_files(tmp_path / "out"):
        assert p.poll() is None and time.monotonic() < deadline, p.communicate()
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err[-3000:]
    first = store.read_results(tmp_path / "out")
    assert 0 < len(first) < 30, len(first)
    r = run(args, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert f"30 cases, {len(first)} already done, {30 - len(first)} run" in r.stdout
    final = store.read_results(tmp_path / "out")
    raw = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert len(final) == len(raw) == 30 and raw["case_id"].is_unique
    kept = final.set_index("case_id").loc[first["case_id"], "finished_at"]
    assert (kept.to_numpy() == first["finished_at"].to_numpy()).all()  # not re-run
    again = run(args, tmp_path)
    assert again.returncode == 0 and "30 already done, 0 run" in again.stdout


def test_a_failing_case_is_recorded_and_the_campaign_goes_on(tmp_path, monkeypatch):
    # 4-bit fixed point cannot be planned for the δ-MPC's QP: those cases fail, the rest runs
    spec = tmp_path / "fail.toml"
    spec.write_text('name = "fail"\nduration = 0.2\nseeds = 2\ncontroller = "delta-mpc"\n'
                    '[grid]\nbits = [4, 16]\n')
    for k, v in env(tmp_path).items():
        monkeypatch.setenv(k, v)
    out = tmp_path / "out"
    assert main(["campaign", str(spec), "-o", str(out), "--workers", "1"]) == 0
    df = store.read_results(out).set_index("case_id")
    assert len(df) == 4
    bad = df[df["bits"] == 4]
    assert (bad["status"].str.startswith("error: ")).all() and (df[df["bits"] == 16]["status"]
                                                                == "ok").all()
    assert "Failed cases" in (out / "summary.md").read_text()
    before = bad["finished_at"]
    assert main(["campaign", str(spec), "-o", str(out), "--workers", "1", "--retry-failed",
                 "--no-summary"]) == 0
    after = store.read_results(out).set_index("case_id")
    assert len(after) == 4
    assert (after.loc[before.index, "finished_at"] > before).all()  # re-run, still one row each
    assert (after[after["bits"] == 16]["finished_at"] == df[df["bits"] == 16]["finished_at"]).all()
