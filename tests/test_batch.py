"""The batch command on a real Dask cluster: jobs file -> outputs and a manifest, per-job errors,
resuming, and a worker killed in the middle of a batch (its jobs are redone elsewhere, nothing
is lost or written twice). The clusters are separate processes: a LocalCluster started by the
command, or a `dask scheduler` and two `dask worker` processes started here."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import wave
from pathlib import Path

import numpy as np
import pytest

from thinkhead_native.batch.jobs import Defaults, read_jobs
from thinkhead_native.batch.manifest import Manifest, is_done, read_records
from thinkhead_native.cluster import connect
from thinkhead_native.errors import InputError, ToolError

distributed = pytest.importorskip("distributed")
DASK = Path(sys.executable).with_name("dask")
#: Safety nets against a hung process; nothing here asserts how long anything takes.
HANG_S = 600


def _wav(path: Path, seconds: float, rate: int = 16000) -> Path:
    t = np.arange(int(seconds * rate)) / rate
    x = (3000 * np.sin(2 * np.pi * 180 * t)).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(x.tobytes())
    return path


def _seg(path: Path, seconds: float) -> Path:
    """A Festival .seg file of `seconds` of speech: pau, then 'b aa' syllables, then pau."""
    lines = ["separator ;", "nfields 1", "#"]
    t, k = 0.2, 0
    lines.append(f"{t:.4f} 100 pau")
    while t < seconds - 0.3:
        t += 0.08 if k % 2 == 0 else 0.14
        lines.append(f"{t:.4f} 100 {'b' if k % 2 == 0 else 'aa'}")
        k += 1
    lines.append(f"{seconds:.4f} 100 pau")
    path.write_text("\n".join(lines) + "\n")
    return path


def _timing_jobs(tmp: Path, n: int, seconds: float, **extra) -> list[dict]:
    jobs = []
    for i in range(n):
        _seg(tmp / f"u{i}.seg", seconds + 0.1 * (i % 3))
        _wav(tmp / f"u{i}.wav", seconds + 0.1 * (i % 3))
        jobs.append({"id": f"u{i}", "timing": f"u{i}.seg", "audio": f"u{i}.wav", **extra})
    return jobs


def _write_jobs(path: Path, jobs: list, raw_lines=()) -> Path:
    path.write_text("".join(json.dumps(j) + "\n" for j in jobs) + "".join(line + "\n" for line in raw_lines))
    return path


def _manifest_lines(outdir: Path) -> list[dict]:
    return [json.loads(x) for x in (outdir / "manifest.jsonl").read_text().splitlines() if x.strip()]


def _batch(args, **kw):
    return subprocess.run(
        [sys.executable, "-m", "thinkhead_native.batch", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=HANG_S,
        **kw,
    )


def _is_mp4(path: Path) -> bool:
    return path.is_file() and path.read_bytes()[4:8] == b"ftyp"


# -- the jobs file --------------------------------------------------------------------------------


def test_jobs_are_checked_line_by_line_and_bad_lines_name_file_and_line(tmp_path):
    _seg(tmp_path / "a.seg", 1.0)
    _wav(tmp_path / "a.wav", 1.0)
    good = [
        {"id": "t1", "text": "Bin blue at f two now.", "outputs": ["mp4", "glb"]},
        {"timing": "a.seg", "audio": "a.wav", "face": "mask", "size": "96x64", "options": {"selection": "dp"}},
    ]
    bad = [
        "not json",
        json.dumps({"text": "x", "colour": "red"}),
        json.dumps({"timing": "a.seg"}),
        json.dumps({"text": "x", "outputs": ["mov"]}),
        json.dumps({"text": "x", "options": {"k": 0}}),
        json.dumps({"timing": "missing.seg", "audio": "a.wav"}),
        json.dumps({"id": "t1", "text": "something else"}),
        json.dumps({"id": "bad id!", "text": "x"}),
        json.dumps({"text": "x", "size": "33x20"}),
    ]
    f = _write_jobs(tmp_path / "jobs.jsonl", good, bad)
    jobs, bad_lines = read_jobs(f, Defaults(face="head"))
    assert [j.line for j in jobs] == [1, 2]
    assert jobs[0].id == "t1" and jobs[0].outputs == ["mp4", "glb"] and jobs[0].spec["face"] == "head"
    assert jobs[1].id == jobs[1].hash and jobs[1].spec["options"]["selection"] == "dp"
    assert jobs[1].spec["size"] == [96, 64] and set(jobs[1].inputs) == {"timing", "audio"}
    assert [b.line for b in bad_lines] == list(range(3, 3 + len(bad)))
    for b, says in zip(
        bad_lines,
        [
            "not JSON",
            "unknown key(s) colour",
            "needs text, timing + audio",
            "outputs must be",
            "options: ",
            "cannot read",
            "already the job of line 1",
            "id must be",
            "size must be even",
        ],
    ):
        assert b.error.startswith(f"{f}:{b.line}: ") and says in b.error, b.error


def test_the_hash_follows_the_inputs_and_settings_and_reading_again_gives_the_same(tmp_path):
    _seg(tmp_path / "a.seg", 1.0)
    _wav(tmp_path / "a.wav", 1.0)
    f = _write_jobs(tmp_path / "jobs.jsonl", [{"timing": "a.seg", "audio": "a.wav"}])
    h1 = read_jobs(f)[0][0].hash
    assert read_jobs(f)[0][0].hash == h1
    assert read_jobs(f, Defaults(fps=30))[0][0].hash != h1  # another default: another job
    _wav(tmp_path / "a.wav", 1.1)
    assert read_jobs(f)[0][0].hash != h1  # another sound: another job


def test_inputs_are_read_again_when_sent_and_a_changed_one_is_refused(tmp_path):
    _seg(tmp_path / "a.seg", 1.0)
    _wav(tmp_path / "a.wav", 1.0)
    job = read_jobs(_write_jobs(tmp_path / "jobs.jsonl", [{"timing": "a.seg", "audio": "a.wav"}]))[0][0]
    assert job.read_inputs() == {
        "timing": (tmp_path / "a.seg").read_bytes(),
        "audio": (tmp_path / "a.wav").read_bytes(),
    }
    _wav(tmp_path / "a.wav", 1.2)
    with pytest.raises(InputError, match="changed since the jobs file was read"):
        job.read_inputs()
    (tmp_path / "a.seg").unlink()
    with pytest.raises(InputError, match="a.seg: cannot read the job's timing"):
        job.read_inputs()


def test_an_unreadable_jobs_file_is_one_error(tmp_path):
    with pytest.raises(InputError, match="cannot read the jobs file"):
        read_jobs(tmp_path / "none.jsonl")


def test_manifest_skips_a_torn_line_and_appends_after_it(tmp_path):
    (tmp_path / "a.mp4").write_bytes(b"x")
    with Manifest(tmp_path) as m:
        m.append({"id": "a", "hash": "h", "status": "ok", "outputs": {"mp4": "a.mp4"}})
    with open(tmp_path / "manifest.jsonl", "ab") as f:
        f.write(b'{"id": "b", "hash": "h", "sta')  # a write cut short
    with Manifest(tmp_path) as m:
        m.append({"id": "c", "hash": "h", "status": "error", "error": "bad"})
    recs = read_records(tmp_path / "manifest.jsonl")
    assert sorted(recs) == ["a", "c"]
    assert is_done(recs["a"], "h", tmp_path) and not is_done(recs["a"], "other", tmp_path)
    assert not is_done(recs["c"], "h", tmp_path)
    (tmp_path / "a.mp4").unlink()
    assert not is_done(recs["a"], "h", tmp_path)  # its output is gone: do it again


# -- a local cluster: outputs, errors, resuming -------------------------------------------------------


@pytest.mark.slow
def test_local_batch_writes_outputs_and_manifest_keeps_going_after_errors_and_resumes(tmp_path):
    jobs = _timing_jobs(tmp_path, 3, 1.0, face="mask", size="96x64", fps=10)
    jobs[1]["outputs"] = ["mp4", "glb", "csv"]
    (tmp_path / "broken.seg").write_text("separator ;\nnfields 1\n#\n0.5 100 zz-not-a-phone\n")
    jobs.append({"id": "broken", "timing": "broken.seg", "audio": "u0.wav"})
    f = _write_jobs(tmp_path / "jobs.jsonl", jobs, ["{not json"])
    out = tmp_path / "out"
    r = _batch([f, "-o", out, "--workers", "2"])
    assert r.returncode == 1, r.stderr  # a job failed
    assert "3 jobs done, 0 done before, 2 failed" in r.stderr
    assert "[4/4] " in r.stderr  # progress: a line a finished job when stderr is not a terminal
    recs = read_records(out / "manifest.jsonl")
    assert {k: v["status"] for k, v in recs.items()} == {
        "u0": "ok",
        "u1": "ok",
        "u2": "ok",
        "broken": "error",
        "line5": "error",
    }
    assert "broken.seg" in recs["broken"]["error"] and f"{f}:5: not JSON" in recs["line5"]["error"]
    assert recs["u1"]["outputs"] == {"mp4": "u1.mp4", "glb": "u1.glb", "csv": "u1.csv", "pcs_csv": "u1.pcs.csv"}
    for i in range(3):
        assert _is_mp4(out / f"u{i}.mp4")
        assert recs[f"u{i}"]["summary"]["fps"] == 10 and recs[f"u{i}"]["summary"]["phones"] > 3
        assert recs[f"u{i}"]["cpu_seconds"] > 0
    assert (out / "u1.glb").read_bytes()[:4] == b"glTF" and (out / "u1.pcs.csv").is_file()
    # Two workers shared the jobs, each loading its head once: later jobs found it warm.
    per_worker: dict = {}
    for rec in _manifest_lines(out):
        if "pid" in rec:
            per_worker.setdefault(rec["pid"], []).append(rec["warm"])
    assert per_worker and all(warm[0] is False and all(warm[1:]) for warm in per_worker.values()), per_worker
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]  # no temporary file left
    first = _manifest_lines(out)

    # A rerun does only what is not done: the two failures again, nothing else.
    r = _batch([f, "-o", out, "--workers", "1", "-q"])
    assert r.returncode == 1 and "0 jobs done, 3 done before, 2 failed" in r.stderr, r.stderr
    again = _manifest_lines(out)
    assert again[: len(first)] == first
    assert sorted(rec["id"] for rec in again[len(first) :]) == ["broken", "line5"]


# -- a cluster of separate processes, one worker killed in the middle ----------------------------------


class Cluster:
    """`dask scheduler` and `dask worker` processes, their logs in `folder`."""

    def __init__(self, folder: Path, env: dict | None = None):
        self.folder = folder
        self.scheduler_file = folder / "scheduler.json"
        self.procs: dict = {}
        self.logs: dict = {}
        self.alive: set = set()
        self.env = env

    def start(self, name: str, *args):
        log = self.folder / f"{name}.log"
        self.logs[name] = log
        with open(log, "wb") as err:  # the child keeps its own descriptor
            self.procs[name] = subprocess.Popen(
                [str(DASK), *args], stdout=subprocess.DEVNULL, stderr=err, cwd=self.folder, env=self.env
            )
        self.alive.add(name)
        return self.procs[name]

    def start_scheduler(self):
        self.start(
            "scheduler",
            "scheduler",
            "--scheduler-file",
            str(self.scheduler_file),
            "--port",
            "0",
            "--no-dashboard",
            "--host",
            "127.0.0.1",
        )
        self.wait_for(lambda: self.scheduler_file.is_file(), "the scheduler file")

    def start_worker(self, name: str):
        (self.folder / name).mkdir()
        return self.start(
            name,
            "worker",
            "--scheduler-file",
            str(self.scheduler_file),
            "--nthreads",
            "1",
            "--no-nanny",
            "--no-dashboard",
            "--name",
            name,
            "--local-directory",
            str(self.folder / name),
            "--host",
            "127.0.0.1",
        )

    def wait_for(self, ready, what: str):
        deadline = time.monotonic() + HANG_S
        while not ready():
            for name, p in self.procs.items():
                if p.poll() is not None and name in self.alive:
                    raise AssertionError(
                        f"{name} exited while waiting for {what}: {self.logs[name].read_text()[-3000:]}"
                    )
            if time.monotonic() > deadline:
                raise AssertionError(f"gave up waiting for {what}")
            time.sleep(0.02)

    def log_of(self, name: str) -> str:
        return self.logs[name].read_text(errors="replace")

    def stop(self):
        # The workers first: a worker whose scheduler is gone waits for it before it exits.
        order = [p for n, p in self.procs.items() if n != "scheduler"] + [self.procs["scheduler"]]
        for p in order:
            if p.poll() is None:
                p.terminate()
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _running_job(log: str) -> str | None:
    """A job the worker's log shows started and not finished."""
    started, finished = [], set()
    for line in log.splitlines():
        if " started" in line and "- thinkhead batch - job " in line:
            started.append(line.split("job ", 1)[1].split(" ", 1)[0])
        elif " finished:" in line and "- thinkhead batch - job " in line:
            finished.add(line.split("job ", 1)[1].split(" ", 1)[0])
    running = [j for j in started if j not in finished]
    return running[0] if running else None


@pytest.fixture
def cluster(tmp_path):
    if not DASK.exists():
        pytest.fail(f"{DASK} not found: install the test extra (distributed)")
    c = Cluster(tmp_path)
    try:
        c.start_scheduler()
        c.start_worker("w1")
        c.start_worker("w2")
        yield c
    finally:
        c.stop()


@pytest.mark.slow
def test_a_worker_killed_in_the_middle_of_a_batch_loses_nothing_and_writes_nothing_twice(tmp_path, cluster):
    jobs = _timing_jobs(tmp_path, 12, 3.0, face="mask", size="96x64", outputs=["mp4", "fap"])
    f = _write_jobs(tmp_path / "jobs.jsonl", jobs)
    out = tmp_path / "out"
    client = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "thinkhead_native.batch",
            str(f),
            "-o",
            str(out),
            "--cluster",
            str(cluster.scheduler_file),
            "--workers",
            "2",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # Freeze a worker while its log shows a job started and not finished, so that the job is
        # surely in the middle when the worker is killed; if it finished meanwhile, let it go on.
        victim = job = None
        deadline = time.monotonic() + HANG_S
        while victim is None:
            assert client.poll() is None, "the batch ended before a worker could be killed: " + client.stderr.read()
            assert time.monotonic() < deadline, "no worker was seen running a job"
            for name in ("w1", "w2"):
                if _running_job(cluster.log_of(name)):
                    proc = cluster.procs[name]
                    proc.send_signal(signal.SIGSTOP)
                    job = _running_job(cluster.log_of(name))
                    if job is not None:
                        cluster.alive.discard(name)
                        proc.kill()
                        proc.wait()
                        victim = name
                        break
                    proc.send_signal(signal.SIGCONT)
            time.sleep(0.01)
        stdout, stderr = client.communicate(timeout=HANG_S)
    finally:
        if client.poll() is None:
            client.kill()
            client.wait()
    assert client.returncode == 0, stderr
    assert "12 jobs done, 0 done before, 0 failed" in stderr
    victim_pid = cluster.procs[victim].pid
    survivor = "w2" if victim == "w1" else "w1"
    lines = _manifest_lines(out)
    # Nothing lost, nothing twice: one record a job, every one done, every output there once.
    assert sorted(rec["id"] for rec in lines) == sorted(j["id"] for j in jobs)
    assert all(rec["status"] == "ok" for rec in lines)
    by_id = {rec["id"]: rec for rec in lines}
    # The job that was in the middle on the killed worker was done again by the other one.
    assert by_id[job]["pid"] == cluster.procs[survivor].pid != victim_pid
    assert f"job {job} started" in cluster.log_of(survivor)
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(["manifest.jsonl"] + [f"u{i}{ext}" for i in range(12) for ext in (".mp4", ".fap")])
    assert all(_is_mp4(out / f"u{i}.mp4") for i in range(12))
    # The killed worker's scratch files are in its own folder, never in the output folder.
    assert not list(out.glob(".*"))


@pytest.mark.slow
def test_a_rerun_on_the_cluster_skips_what_is_done(tmp_path, cluster):
    jobs = _timing_jobs(tmp_path, 2, 1.0, face="mask", size="96x64", fps=10)
    f = _write_jobs(tmp_path / "jobs.jsonl", jobs)
    out = tmp_path / "out"
    address = json.loads(cluster.scheduler_file.read_text())["address"]
    r = _batch([f, "-o", out, "--cluster", address, "--workers", "2"])
    assert r.returncode == 0 and "2 jobs done" in r.stderr, r.stderr
    (out / "u1.mp4").unlink()  # an output lost since: that job is redone
    r = _batch([f, "-o", out, "--cluster", address])
    assert r.returncode == 0 and "1 jobs done, 1 done before, 0 failed" in r.stderr, r.stderr
    assert _is_mp4(out / "u1.mp4") and len(_manifest_lines(out)) == 3


def test_no_scheduler_at_the_address_is_a_tool_error():
    with pytest.raises(ToolError, match=r"^tcp://127.0.0.1:9: no Dask scheduler answered"):
        with connect("tcp://127.0.0.1:9", timeout=1):
            pass


# -- the database build and the evaluation's folds on the same engine ---------------------------------


def _run_module(module: str, args, env) -> subprocess.CompletedProcess:
    r = subprocess.run(
        [sys.executable, "-m", module, *map(str, args)], capture_output=True, text=True, timeout=HANG_S, env=env
    )
    assert r.returncode == 0, r.stderr[-3000:]
    return r


@pytest.mark.corpus
@pytest.mark.slow
def test_build_db_and_evaluate_folds_on_a_cluster_match_the_local_runs(corpus_dir, tmp_path):
    import os

    from thinkhead_native.motion.database import MotionDatabase

    ids = corpus_dir.joinpath("ids.txt").read_text().split()[:4]
    (tmp_path / "ids.txt").write_text("\n".join(ids))
    caches = {k: tmp_path / f"cache-{k}" for k in ("local", "client", "workers")}
    env = {k: {**os.environ, "THINKHEAD_CACHE": str(v)} for k, v in caches.items()}
    common = [corpus_dir, "--ids", tmp_path / "ids.txt"]
    _run_module("thinkhead_native.build_db", [*common, "-o", tmp_path / "local.thdb", "--jobs", "1"], env["local"])
    (tmp_path / "cluster").mkdir()
    c = Cluster(tmp_path / "cluster", env=env["workers"])
    try:
        c.start_scheduler()
        c.start_worker("w1")
        c.start_worker("w2")
        _run_module(
            "thinkhead_native.build_db",
            [*common, "-o", tmp_path / "cluster.thdb", "--cluster", c.scheduler_file],
            env["client"],
        )
        # The tracking and the alignment ran on the workers: their cache has them, the client's not.
        assert len(list(caches["workers"].rglob("*.json"))) >= len(ids)
        assert not caches["client"].exists() or not any(p.is_file() for p in caches["client"].rglob("*"))
        local, remote = MotionDatabase.load(tmp_path / "local.thdb"), MotionDatabase.load(tmp_path / "cluster.thdb")
        assert remote.sentence_ids == local.sentence_ids
        np.testing.assert_array_equal(remote.pcs_src, local.pcs_src)
        np.testing.assert_array_equal(remote.phone_start, local.phone_start)

        # The folds on the cluster give the rows the local evaluation gives, in the same order.
        ev = ["--corpus", corpus_dir, "--ids", tmp_path / "ids.txt", "--folds", "2"]
        _run_module("thinkhead_native.evaluate", [*ev, "--json", tmp_path / "local.json"], env["workers"])
        r = _run_module(
            "thinkhead_native.evaluate",
            [*ev, "--json", tmp_path / "cluster.json", "--cluster", c.scheduler_file],
            env["workers"],
        )
        assert "fold 2/2: database of" in r.stderr and " done" in r.stderr
    finally:
        c.stop()
    rows = {k: json.loads((tmp_path / f"{k}.json").read_text())["sentences"] for k in ("local", "cluster")}
    assert rows["cluster"] == rows["local"] and len(rows["local"]) >= 3
