"""Record a corpus of one speaker reading a script, checking every take at once.

    python -m thinkhead_native.record SCRIPT -o CORPUS_DIR [--input DEVICE_OR_FILE]
        [--audio FORMAT:DEVICE] [--redo] [--yes]

SCRIPT: one prompt a line, ``ID<tab>text`` or the text alone (the shipped
``data/recording_script.txt``: 200 sentences chosen for English diphone and triphone coverage;
``python -m thinkhead_native.prompts`` makes others). Every word must be in the CMU lexicon
(checked before the first take). For each prompt the terminal shows the sentence; Enter starts
the take, Enter again stops it (a file input stops at its end). The take is then checked: a
face in the frames, speech in the sound, the speech aligned with the prompt, not clipped. Keep
it (Enter), redo it (r), skip the prompt (s) or quit (q); a take that fails its check is redone
unless you keep it anyway (k). Kept takes are ``CORPUS_DIR/video/<id>.mp4`` with the prompt as
``text/<id>.txt`` and ``ids.txt``: what ``python -m thinkhead_native.build_db`` reads. Prompts
already recorded are skipped (--redo records them again), so a session can be resumed.

--input: ``/dev/video0`` (default; v4l2, with the sound from --audio, default pulse:default;
e.g. alsa:hw:1), a video file, a pattern with ``{id}`` (a folder of recordings, one a prompt)
or raw ffmpeg input arguments (``"-f avfoundation -i 0:0"``). --yes keeps every take that
passes its check and skips the questions (to import recordings). See docs/recording.md.
"""

from __future__ import annotations

import argparse
import sys

from .cli import ArgumentParser, main_guard

_KEEP, _REDO, _SKIP, _QUIT = "keep", "redo", "skip", "quit"


def _ask(question: str) -> str:
    """One answer line from the speaker (standard input); "q" at its end."""
    try:
        return input(question).strip().lower()
    except EOFError:
        print()
        return "q"


def _after_take(check, assume_yes: bool) -> str:
    if assume_yes:
        return _KEEP if check.ok else _SKIP
    while True:
        if check.ok:
            a = _ask("  Enter: keep it, r: redo, q: quit > ")
            choice = {"": _KEEP, "k": _KEEP, "r": _REDO, "s": _SKIP, "q": _QUIT}.get(a)
        else:
            a = _ask("  Enter/r: redo, k: keep it anyway, s: skip this prompt, q: quit > ")
            choice = {"": _REDO, "r": _REDO, "k": _KEEP, "s": _SKIP, "q": _QUIT}.get(a)
        if choice:
            return choice


@main_guard
def main(argv=None):
    from pathlib import Path

    from .build import prompts, recording
    from .build.corpus import video_path
    from .errors import InputError, ToolError

    ap = ArgumentParser(
        prog="python -m thinkhead_native.record",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("script", help="the prompts, one a line (ID<tab>text or the text)")
    ap.add_argument("-o", "--output", required=True, metavar="CORPUS_DIR", help="corpus directory to write")
    ap.add_argument("--input", default="/dev/video0", help="camera device, video file, {id} pattern or ffmpeg args")
    ap.add_argument("--audio", default=recording.DEFAULT_AUDIO, help="sound input beside a camera (FORMAT:DEVICE)")
    ap.add_argument("--redo", action="store_true", help="record again the prompts that are already recorded")
    ap.add_argument("--yes", action="store_true", help="keep every take that passes its check, ask nothing")
    args = ap.parse_args(argv)

    script = prompts.read_script(args.script)
    for p in script:  # every word pronounceable before the first take
        try:
            recording.prompt_words(p.text)
        except InputError as exc:
            raise InputError(f"{p.where}: {exc}") from None
    corpus = Path(args.output)
    (corpus / "video").mkdir(parents=True, exist_ok=True)
    order = [p.id for p in script]
    kept = skipped = 0
    for k, p in enumerate(script, 1):
        if video_path(corpus, p.id).is_file() and not args.redo:
            continue
        print(f"\n[{k}/{len(script)}] {p.id}\n\n    {p.text}\n", flush=True)
        choice = _REDO
        while choice == _REDO:
            input_args, live = recording.input_arguments(args.input, p.id, args.audio)
            if not args.yes:
                a = _ask("  Enter: record, s: skip, q: quit > ")
                if a in ("s", "q"):
                    choice = _SKIP if a == "s" else _QUIT
                    break
            take = recording.take_path(corpus, p.id)
            print("  recording" + (" ... Enter: stop" if live else " ..."), flush=True)
            try:
                recording.record_take(input_args, take, live, lambda: _ask(""))
                check = recording.check_take(take, p.text)
            except (InputError, ToolError) as exc:
                print(f"  take failed: {exc}", flush=True)
                take.unlink(missing_ok=True)
                if args.yes:
                    choice = _SKIP
                    break
                choice = _QUIT if _ask("  Enter: try again, q: quit > ") == "q" else _REDO
                continue
            print(f"  {check.summary()}", flush=True)
            choice = _after_take(check, args.yes)
        if choice == _KEEP:
            recording.keep_take(corpus, p.id, p.text, order)
            kept += 1
        else:
            recording.take_path(corpus, p.id).unlink(missing_ok=True)
            skipped += choice == _SKIP
        if choice == _QUIT:
            break
    have = [i for i in order if video_path(corpus, i).is_file()]
    print(
        f"\n{corpus}: {len(have)} of {len(script)} prompts recorded ({kept} kept now, {skipped} skipped)."
        f"\nBuild it: python -m thinkhead_native.build_db {corpus} -o {corpus}.thdb"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
