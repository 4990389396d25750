"""What runs on a worker: the warm heads (a Dask worker plugin) and one job.

`WarmHeads` is registered once by the client; every worker of the cluster, and every worker
that joins later, gets it. It loads the database once and keeps a `TalkingHead` per (voice,
TTS engine): Festival, the GL contexts and the head asset stay warm for all the worker's jobs.
A job writes its files into a scratch folder of the worker (inside Dask's own local directory,
which Dask cleans up after a dead worker) and returns their bytes: the client writes the
outputs, once, so a worker killed in the middle of a job leaves nothing in the output folder,
and workers need no shared file system.

Start workers with one thread each (``dask worker ADDRESS --nthreads 1 --nworkers N``): a
worker thread keeps heads of its own (a GL context belongs to the thread that made it), so
more threads a process only cost memory for the same cores.
"""

from __future__ import annotations

import asyncio
import hashlib
import logging
import os
import resource
import socket
import tempfile
import threading
import time
from pathlib import Path

from distributed import WorkerPlugin, get_worker

from ..errors import ThinkheadError
from ..head import TalkingHead
from ..motion.database import MotionDatabase
from ..motion.generator import Generator, GeneratorOptions
from .jobs import OUTPUTS

PLUGIN_PREFIX = "thinkhead-warm-heads"
log = logging.getLogger("thinkhead_native.batch")


class WarmHeads(WorkerPlugin):
    """The warm pipeline of one worker process (see the module docstring).

    db_name, db_bytes: the motion database's file name and contents (None: the shipped one), sent
    with the plugin so that a worker on another machine needs no copy of it. log_jobs: each job's
    start and end in the worker's log (stderr), for a cluster of its own (a local cluster's
    workers share the client's terminal, where the client's progress is enough)."""

    def __init__(self, db_name: str | None = None, db_bytes: bytes | None = None, log_jobs: bool = True):
        self.db_name, self.db_bytes, self.log_jobs = db_name, db_bytes, log_jobs
        # One name per database: a batch with the same database keeps the heads already warm.
        digest = "shipped" if db_bytes is None else hashlib.sha256(db_bytes).hexdigest()[:16]
        self.name = f"{PLUGIN_PREFIX}-{digest}"
        self.heads: dict = {}  # (thread, voice, tts) -> TalkingHead
        self.generators: dict = {}
        self.lock = threading.Lock()  # guards the tables, not the heads (each is one thread's)

    def __getstate__(self):
        return {"db_name": self.db_name, "db_bytes": self.db_bytes, "log_jobs": self.log_jobs}

    def __setstate__(self, state):
        self.__init__(state["db_name"], state["db_bytes"], state["log_jobs"])

    async def setup(self, worker=None):
        if self.log_jobs and not log.handlers:  # the log of `dask worker` tells which job ran where
            handler = logging.StreamHandler()
            handler.setFormatter(logging.Formatter("%(asctime)s - thinkhead batch - %(message)s"))
            log.addHandler(handler)
            log.setLevel(logging.INFO)
        self.address = getattr(worker, "address", None)
        base = getattr(worker, "local_directory", None) or tempfile.gettempdir()
        self.scratch = tempfile.mkdtemp(prefix="thinkhead-batch-", dir=base)
        # Loaded beside the event loop, which must keep answering the scheduler's heartbeats.
        await asyncio.get_running_loop().run_in_executor(None, self.load_database)

    def load_database(self) -> None:
        t0 = time.perf_counter()
        if self.db_bytes is not None:
            path = Path(self.scratch) / (self.db_name or "database.thdb")
            path.write_bytes(self.db_bytes)
            self.db = MotionDatabase.load(path)
        else:
            self.db = MotionDatabase.load(None)
        log.info("worker %s (pid %d): database loaded in %.2f s", self.address, os.getpid(), time.perf_counter() - t0)

    async def teardown(self, worker=None):
        # A head's GL contexts may only be freed by the thread that made them (freeing them from
        # the event loop's thread crashes the next context), so the worker's thread closes its own.
        pool = getattr(worker, "executor", None)
        if pool is not None:
            try:
                await asyncio.wrap_future(pool.submit(self.close_heads_of_this_thread))
            except RuntimeError:  # the pool is already shut down: the process is ending
                pass

    def close_heads_of_this_thread(self) -> None:
        me = threading.get_ident()
        with self.lock:
            mine = [k for k in self.heads if k[0] == me]
            heads = [self.heads.pop(k) for k in mine]
        for head in heads:
            head.close()

    def key(self, spec: dict) -> tuple:
        return (threading.get_ident(), spec["voice"], spec["tts"])

    def head(self, spec: dict) -> TalkingHead:
        """This thread's warm head of the job's voice and TTS engine, made on first use."""
        key = self.key(spec)
        with self.lock:
            head = self.heads.get(key)
        if head is None:
            head = TalkingHead(self.db, voice=spec["voice"], tts=spec["tts"])
            with self.lock:
                self.heads[key] = head
        return head

    def generator(self, options: dict) -> Generator:
        """The generator of these options over the worker's database (the index is built once)."""
        key = tuple(sorted(options.items()))
        with self.lock:
            gen = self.generators.get(key)
        if gen is None:
            gen = Generator(self.db, GeneratorOptions(**options))
            with self.lock:
                self.generators[key] = gen
        return gen

    def run(self, job_id: str, spec: dict, inputs: dict) -> dict:
        """One job: {"status": "ok", "files": {name: bytes}, "summary": ...} or {"status": "error", "error": line}."""
        info = {
            "worker": self.address,
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "warm": self.key(spec) in self.heads,  # the head was loaded by an earlier job
        }
        log.info("job %s started", job_id)
        t0, cpu0 = time.perf_counter(), cpu_seconds()
        with tempfile.TemporaryDirectory(prefix=f"{job_id}.", dir=self.scratch) as tmp:
            try:
                result = self._run(job_id, spec, inputs, Path(tmp))
            except ThinkheadError as exc:
                message = str(exc).replace(tmp + os.sep, "")
                result = {"status": "error", "error": message}
            except (OSError, ValueError) as exc:
                result = {"status": "error", "error": f"{type(exc).__name__}: {exc}".replace(tmp + os.sep, "")}
        # CPU time too (this process's threads and its finished children: ffmpeg): a cost that
        # does not depend on how busy the machine is, for estimates of a cluster's throughput.
        result.update(
            info, seconds_total=round(time.perf_counter() - t0, 4), cpu_seconds=round(cpu_seconds() - cpu0, 4)
        )
        log.info("job %s finished: %s", job_id, result["status"])
        return result

    def _run(self, job_id: str, spec: dict, inputs: dict, tmp: Path) -> dict:
        head = self.head(spec)
        head.generator = self.generator(spec["options"])
        paths = {}
        for key, data in inputs.items():
            paths[key] = tmp / spec[f"{key}_name"]
            paths[key].write_bytes(data)
        if spec["source"] == "text":
            utt = head.say(spec["text"])
        elif spec["source"] == "timing":
            utt = head.from_timing(paths["timing"], paths["audio"])
        else:
            utt = head.from_recording(paths["audio"], spec["transcript"])
        fps, size = float(spec["fps"]), tuple(spec["size"])
        outdir = tmp / "out"
        outdir.mkdir()
        names = {k: job_id + OUTPUTS[k] for k in spec["outputs"]}
        if "mp4" in names:
            head.write_video(utt, outdir / names["mp4"], fps=fps, size=size, texture=spec["texture"], face=spec["face"])
        exports = {k: outdir / n for k, n in names.items() if k != "mp4"}
        if exports:
            t1 = time.perf_counter()
            head.export(utt, exports, fps=fps)
            utt.seconds["export"] = time.perf_counter() - t1
        if utt.wav_path is not None:  # the head's copy of a synthesised sound: one a job, not kept
            utt.wav_path.unlink(missing_ok=True)
        files = {p.name: p.read_bytes() for p in sorted(outdir.iterdir())}
        return {"status": "ok", "files": files, "summary": utt.summary(fps)}


def cpu_seconds() -> float:
    """CPU seconds used by this process and its waited-for children so far."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def run_job(plugin_name: str, job_id: str, spec: dict, inputs: dict) -> dict:
    """The task the client submits: the job on this worker's warm heads."""
    plugin = get_worker().plugins[plugin_name]
    assert isinstance(plugin, WarmHeads)  # registered by runner.register_heads under this name
    return plugin.run(job_id, spec, inputs)


def has_plugin(name: str, dask_scheduler=None) -> bool:
    """Run on the scheduler: whether the workers' plugin `name` is registered there already."""
    return name in dask_scheduler.worker_plugins
