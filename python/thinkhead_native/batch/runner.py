"""The client's side of a batch: the jobs to do, submitted to the cluster a window at a time,
their outputs written (once, atomically) and their records appended to the manifest.

A job whose worker dies is rescheduled by Dask on another worker; the client writes the
outputs of the one result it receives per job. A job that fails (bad input, a failing tool,
or a task that killed its workers) gets an error record and the batch goes on.
"""

from __future__ import annotations

import datetime
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from distributed import as_completed

from ..cli import Progress
from ..errors import InputError
from ..files import atomic_output
from .jobs import BadLine, Job
from .manifest import Manifest, is_done, read_records
from .worker import WarmHeads, has_plugin, run_job

#: Jobs in flight per worker thread: enough to keep every worker busy while results travel,
#: few enough that the inputs of a long batch are not all held by the scheduler at once.
IN_FLIGHT_PER_THREAD = 2


@dataclass
class BatchResult:
    done: list = field(default_factory=list)  # ids done in this run
    skipped: list = field(default_factory=list)  # ids done before (manifest)
    failed: dict = field(default_factory=dict)  # id -> error
    client_seconds: float = 0.0  # spent writing outputs and records (the client's cost of the jobs)


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="milliseconds")


def register_heads(client, db=None, log_jobs: bool = True) -> str:
    """The warm-heads plugin of database `db` on every worker (and on those that join later),
    unless an earlier batch registered it: its heads stay warm. Returns the plugin's name."""
    if db is None:
        plugin = WarmHeads(log_jobs=log_jobs)
    else:
        db = Path(db)
        try:
            plugin = WarmHeads(db.name, db.read_bytes(), log_jobs)
        except OSError as exc:
            raise InputError(f"{db}: cannot read the database: {exc.strerror or exc}") from None
    if not client.run_on_scheduler(has_plugin, plugin.name):
        client.register_plugin(plugin, name=plugin.name)
    return plugin.name


def write_outputs(job: Job, result: dict, outdir: Path) -> dict[str, str]:
    """The job's files from a worker's result, each renamed into OUTDIR only when complete."""
    wanted = set(job.output_names().values())
    names = {}
    files = result.get("files", {})
    missing = sorted(wanted - set(files))
    if missing:
        raise OSError(f"the worker returned no {', '.join(missing)}")
    for kind, name in job.output_names().items():
        with atomic_output(outdir / name) as tmp:
            tmp.write_bytes(files[name])
        names[kind] = name
    return names


def run_batch(
    client,
    jobs: list[Job],
    bad: list[BadLine],
    outdir,
    plugin: str,
    progress: bool | None = None,
    log=None,
) -> BatchResult:
    """Run `jobs` on the cluster of `client` with the warm heads of `plugin` (register_heads),
    skipping those the manifest of `outdir` has done; `bad` lines are recorded as errors."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    records = read_records(outdir / "manifest.jsonl")
    res = BatchResult()
    todo = []
    for job in jobs:
        if is_done(records.get(job.id), job.hash, outdir):
            res.skipped.append(job.id)
        else:
            todo.append(job)
    say = log or (lambda msg: None)
    with Manifest(outdir) as manifest:
        for b in bad:
            manifest.append({"id": b.id, "line": b.line, "status": "error", "error": b.error, "finished": _now()})
            res.failed[b.id] = b.error
        bar = Progress(len(todo), "batch", enabled=progress if progress is not None else None)
        by_key = {}
        pending = iter(todo)
        window = as_completed()

        def submit_more():
            limit = max(IN_FLIGHT_PER_THREAD * sum(client.nthreads().values()), 2)
            while window.count() < limit:
                job = next(pending, None)
                if job is None:
                    return
                try:
                    inputs = job.read_inputs()
                except InputError as exc:  # the input went away or changed since it was read
                    finish(job, {"status": "error", "error": str(exc)})
                    continue
                fut = client.submit(run_job, plugin, job.id, job.spec, inputs, key=f"thinkhead-job-{job.id}-{job.hash}")
                by_key[fut.key] = job
                window.add(fut)

        def finish(job: Job, result: dict) -> None:
            t0 = time.perf_counter()
            record = {"id": job.id, "hash": job.hash, "line": job.line}
            if result.get("status") == "ok":
                try:
                    record["outputs"] = write_outputs(job, result, outdir)
                except OSError as exc:
                    result = {**result, "status": "error", "error": f"writing the outputs: {exc}"}
            record.update({k: v for k, v in result.items() if k != "files"}, finished=_now())
            manifest.append(record)
            res.client_seconds += time.perf_counter() - t0
            if record["status"] == "ok":
                res.done.append(job.id)
            else:
                res.failed[job.id] = record["error"]
            bar.update(1, job.id)
            if not bar.enabled:
                n = len(res.done) + len(res.failed) - len(bad)
                note = f" ({record['error']})" if record["status"] != "ok" else ""
                say(f"[{n}/{len(todo)}] {job.id}: {record['status']}{note}")

        submit_more()
        for fut in window:
            job = by_key.pop(fut.key)
            try:
                result = fut.result()
            except Exception as exc:  # the task itself failed (e.g. it killed its workers)
                result = {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
            finally:
                fut.release()
            finish(job, result)
            submit_more()
        bar.close()
    return res


def print_summary(res: BatchResult, outdir, stream=None) -> None:
    stream = stream or sys.stderr
    print(
        f"{len(res.done)} jobs done, {len(res.skipped)} done before, {len(res.failed)} failed; "
        f"manifest {Path(outdir) / 'manifest.jsonl'}",
        file=stream,
    )
