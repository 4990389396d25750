"""Render many jobs at once, on this machine or on a Dask cluster of many.

    python -m thinkhead_native.batch JOBS.jsonl -o OUTDIR [--cluster ADDRESS] [--workers N]

Each line of JOBS.jsonl is a job (a JSON object):

    {"id": "hello", "text": "Bin blue at f two now.", "outputs": ["mp4", "glb"]}
    {"timing": "utt.seg", "audio": "utt.wav", "outputs": ["mp4", "csv"], "face": "mask", "size": "320x240"}
    {"audio": "me.wav", "transcript": "what I said", "options": {"selection": "dp"}}

Sources: text (Festival or espeak), timing + audio (own phone timing and its sound), audio +
transcript (a recording, force-aligned). outputs: mp4, glb, fap, blendshapes, csv (default
mp4), written as OUTDIR/<id>.<ext>. fps, size, face, texture, voice, tts and options (generator
options) override the defaults given here as flags. Paths are relative to the jobs file.

Without --cluster a local cluster of --workers processes (default one per CPU) runs the jobs;
--cluster ADDRESS (tcp://host:8786, or a scheduler file) joins a running one (`dask scheduler`,
`dask worker ADDRESS --nthreads 1`; with --workers N, waits for N workers). Every worker keeps a
warm head (database, Festival, GL context) for all its jobs. OUTDIR/manifest.jsonl gets one
record a finished job (its outputs, where and how long it ran, or its error); a failed job
does not stop the batch, and a rerun skips the jobs done before. Exit status 1 if a job failed.
"""

from __future__ import annotations

import argparse
import sys

from ..cli import ArgumentParser, frame_rate, main_guard, positive, video_size


def parser() -> argparse.ArgumentParser:
    from ..head import DEFAULT_FACE, FACES
    from ..motion import generator

    p = ArgumentParser(
        prog="python -m thinkhead_native.batch",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("jobs", help="jobs file: one JSON object a line")
    p.add_argument("-o", "--output", required=True, help="output folder (the outputs and manifest.jsonl)")
    eng = p.add_argument_group("engine")
    eng.add_argument("--cluster", metavar="ADDRESS", help="scheduler address or scheduler file of a running cluster")
    eng.add_argument(
        "--workers", type=positive(int), help="local worker processes (default one per CPU); with --cluster: wait for N"
    )
    d = p.add_argument_group("defaults of the jobs")
    d.add_argument("--db", help="motion database (default: the shipped one); sent to every worker")
    d.add_argument("--tts", choices=["festival", "espeak"], default="festival", help="TTS engine")
    d.add_argument("--voice", help="Festival voice kal (default) or slt; espeak voice name")
    d.add_argument("--fps", type=frame_rate, default=25.0, help="frames per second (default 25)")
    d.add_argument("--size", type=video_size, default=(640, 480), help="video size WxH (default 640x480)")
    d.add_argument("--face", choices=FACES, default=DEFAULT_FACE, help="head (default) or mask")
    d.add_argument("--no-texture", action="store_true", help="with --face mask: plain skin")
    # Every generator option but the stream's look-ahead (a job's "options" may set them too).
    generator.add_option_flags(d, [k for k in generator.GeneratorOptions().to_dict() if k != "dp_lag"])
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors and the summary")
    return p


@main_guard
def main(argv=None):
    # Imported inside the guard: numpy, the C++ core and Dask take a moment to load.
    from .. import cluster
    from ..motion import generator

    args = parser().parse_args(argv)
    cluster.require()
    from .jobs import Defaults, read_jobs
    from .runner import print_summary, register_heads, run_batch

    defaults = Defaults(
        fps=args.fps,
        size=args.size,
        face=args.face,
        texture=not args.no_texture,
        voice=args.voice,
        tts=args.tts,
        options=generator.options_from_flags(args),
    )
    jobs, bad = read_jobs(args.jobs, defaults)

    def log(msg):
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    for b in bad:
        print(f"error: {b.error}", file=sys.stderr)
    with cluster.connect(args.cluster, args.workers) as client:
        log(f"{len(jobs)} jobs on {len(client.nthreads())} workers ({args.cluster or 'local cluster'})")
        plugin = register_heads(client, args.db, log_jobs=bool(args.cluster))
        res = run_batch(client, jobs, bad, args.output, plugin, progress=False if args.quiet else None, log=log)
    print_summary(res, args.output)
    return 1 if res.failed else 0


if __name__ == "__main__":
    sys.exit(main())
