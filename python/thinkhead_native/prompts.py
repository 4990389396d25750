"""A recording script that covers English, and how much of English a script covers.

    python -m thinkhead_native.prompts coverage SCRIPT_OR_CORPUS ... [--against TEXT] [--json OUT]
    python -m thinkhead_native.prompts select [--pool POOL] -n 200 -o SCRIPT
    python -m thinkhead_native.prompts table [--pool POOL] [--grid CORPUS] [--sizes 50,100,200,400]

coverage: for each script file (``ID<tab>text`` or one sentence a line; # comments) or corpus
directory (``text/<id>.txt`` or GRID's ``align/<id>.align`` transcripts), the share of English's
diphone and triphone occurrences its sentences hold (--against: also the share of a given
text's occurrences, e.g. data/free_text.txt). English's units are weighted by word
frequency (wordfreq's 50,000 most frequent English words) through the CMU lexicon of Festival's
festlex-cmu (the same pronunciations the build uses for plain transcripts). select: the greedy
choice of N sentences from a pool (default: the shipped CMU ARCTIC prompts) that covers the
most, written as a script. table: coverage against the number of greedily chosen sentences, the
pool's first sentences unchosen, the whole pool and a GRID corpus, as a Markdown table.
See docs/recording.md.
"""

from __future__ import annotations

import argparse
import json
import sys

from .cli import ArgumentParser, main_guard

COLUMNS = ("sentences", "words", "phones", "diphone_types", "triphone_types", "diphone_share", "triphone_share")


def _sizes(text: str) -> list[int]:
    from .errors import UsageError

    try:
        sizes = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise UsageError(f"--sizes: expected numbers separated by commas, got {text!r}") from None
    if not sizes or min(sizes) < 1:
        raise UsageError(f"--sizes: expected positive numbers, got {text!r}")
    return sizes


def _items(source, strict: bool = True):
    """([(prompt, phones)], [why left out]) of a script file or a corpus directory (GRID's
    letters as spoken); strict: an InputError for a word the lexicon cannot pronounce."""
    from pathlib import Path

    from .build import prompts
    from .speech.align import GRID_LETTERS

    if Path(source).is_dir():
        sentences = prompts.corpus_sentences(source)
        grid = any(s.where.endswith(".align") for s in sentences)
        return prompts.pronounced(sentences, GRID_LETTERS if grid else None, strict)
    return prompts.pronounced(prompts.read_script(source), strict=strict)


def _row(name: str, cov) -> str:
    return (
        f"| {name} | {cov.sentences} | {cov.words} | {cov.phones} | {cov.diphone_types} | "
        f"{100 * cov.diphone_share:.1f}% | {cov.triphone_types} | {100 * cov.triphone_share:.1f}% |"
    )


TABLE_HEAD = (
    "| script | sentences | words | phones | diphone types | diphone occurrences | triphone types "
    "| triphone occurrences |\n|---|---:|---:|---:|---:|---:|---:|---:|"
)


@main_guard
def main(argv=None):
    from pathlib import Path

    from .build import prompts
    from .files import atomic_output

    ap = ArgumentParser(
        prog="python -m thinkhead_native.prompts",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("coverage", help="the English coverage of scripts or corpora")
    c.add_argument("sources", nargs="+", metavar="SCRIPT_OR_CORPUS")
    c.add_argument("--json", metavar="OUT", help="also write the figures as JSON ('-': standard output only)")
    c.add_argument(
        "--against",
        metavar="TEXT_FILE",
        help="also the share of this text's diphone and triphone occurrences each source holds",
    )
    s = sub.add_parser("select", help="choose a script from a pool of sentences, greedily")
    s.add_argument("--pool", default=str(prompts.POOL_FILE), help="pool script (default: the CMU ARCTIC prompts)")
    s.add_argument("-n", type=int, default=200, help="how many sentences (default 200)")
    s.add_argument("-o", "--output", required=True, help="script file to write")
    t = sub.add_parser("table", help="coverage against the number of sentences, as Markdown")
    t.add_argument("--pool", default=str(prompts.POOL_FILE), help="pool script (default: the CMU ARCTIC prompts)")
    t.add_argument("--grid", metavar="CORPUS", help="also a corpus directory (e.g. GRID's)")
    t.add_argument("--sizes", default="50,100,200,400", help="script sizes (default 50,100,200,400)")
    args = ap.parse_args(argv)

    if args.command == "coverage":
        result = {src: _items(src, strict=False) for src in args.sources}
        covs = {src: prompts.coverage(items) for src, (items, _) in result.items()}
        report = {k: v.as_dict() for k, v in covs.items()}
        if args.against:
            text, _ = _items(args.against, strict=False)
            for src, (items, _) in result.items():
                di, tri = prompts.token_shares(items, text)
                report[src]["against"] = {"text": args.against, "diphone_share": di, "triphone_share": tri}
        if args.json == "-":
            print(json.dumps(report, indent=1))
            return 0
        print(TABLE_HEAD)
        for src, cov in covs.items():
            print(_row(src, cov))
        if args.against:
            print(f"\nof the diphone and triphone occurrences of {args.against} (sentences it can pronounce):")
            for src in covs:
                a = report[src]["against"]
                print(f"  {src}: {100 * a['diphone_share']:.1f}% and {100 * a['triphone_share']:.1f}%")
        for src, (_, dropped) in result.items():
            if dropped:
                print(f"{src}: {len(dropped)} sentence(s) left out, a word the lexicon lacks; the first: {dropped[0]}")
        if args.json:
            with atomic_output(args.json) as tmp:
                Path(tmp).write_text(json.dumps(report, indent=1) + "\n")
        return 0

    if args.command == "select":
        if args.n < 1:
            from .errors import UsageError

            raise UsageError(f"-n: expected a positive number of sentences, got {args.n}")
        items, dropped = prompts.pronounced(prompts.read_script(args.pool), strict=False)
        chosen = prompts.greedy_select(items, args.n)
        cov = prompts.coverage(chosen)
        header = (
            f"Recording script: {len(chosen)} sentences chosen greedily for English diphone and triphone\n"
            f"coverage (python -m thinkhead_native.prompts select -n {args.n}) from {Path(args.pool).name}\n"
            f"({len(items)} sentences the CMU lexicon pronounces, {len(dropped)} left out), in the order chosen;\n"
            "the pool's source and licence follow. Covers "
            f"{100 * cov.diphone_share:.1f}% of English diphone and {100 * cov.triphone_share:.1f}% of "
            "triphone occurrences.\nRecord it with: python -m thinkhead_native.record THIS_FILE -o CORPUS_DIR"
        )
        if Path(args.pool).resolve() == prompts.POOL_FILE:
            header += "\n\n" + "\n".join(_pool_licence(prompts.POOL_FILE))
            header += f"\nModified again for this script: {len(chosen)} of the prompts, in the order chosen."
        prompts.write_script(args.output, [p for p, _ in chosen], header)
        print(
            f"wrote {args.output}: {len(chosen)} sentences, {cov.words} words; English diphones "
            f"{100 * cov.diphone_share:.1f}%, triphones {100 * cov.triphone_share:.1f}% (by occurrence)"
        )
        return 0

    sizes = _sizes(args.sizes)
    items, dropped = prompts.pronounced(prompts.read_script(args.pool), strict=False)
    units = prompts.english_units()
    chosen = prompts.greedy_select(items, max(sizes), units)
    pool = Path(args.pool).name
    print(
        f"English units: {units.words} of wordfreq's {prompts.ENGLISH_WORDS} most frequent words pronounced "
        f"({100 * units.pronounced_share:.1f}% of their frequency); pool {pool}: {len(items)} sentences "
        f"({len(dropped)} left out: a word the lexicon lacks)\n"
    )
    print(TABLE_HEAD)
    for n in sizes:
        print(_row(f"greedy {n}", prompts.coverage(chosen[:n], units)))
    for n in sizes:
        if n <= len(items):
            print(_row(f"first {n} of the pool", prompts.coverage(items[:n], units)))
    print(_row(f"the whole pool ({pool})", prompts.coverage(items, units)))
    if args.grid:
        print(_row(f"{Path(args.grid).name} (all)", prompts.coverage(_items(args.grid)[0], units)))
    return 0


def _pool_licence(path) -> list[str]:
    """The pool's own header lines (source and licence), carried into a script chosen from it."""
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        out.append(line[1:].removeprefix(" "))
    return out


if __name__ == "__main__":
    sys.exit(main())
