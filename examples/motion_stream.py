"""Phones one at a time in, face frames out as soon as they are final.

    .venv/bin/python examples/motion_stream.py

What an agent does when its speech engine (or an aligner, or a recogniser) hands over phones
as they are made: each push returns the frames that no later phone can change (two phones of
look-ahead); finish() gives the rest.
"""

from __future__ import annotations

from thinkhead_native import TalkingHead


def main() -> None:
    with TalkingHead() as head:
        timing = head.say("Set green by k seven soon.").timing  # stand-in for phones arriving live
        stream = head.motion_stream(fps=25.0)
        total = 0
        for phone, start, end in timing:
            chunk = stream.push(phone, start, end)
            total += len(chunk)
            if len(chunk):
                print(f"after {phone:>3} (ends {end:5.2f} s): frames {chunk.start}..{chunk.end - 1} final")
        rest = stream.finish()
        total += len(rest)
    print(f"finish: frames {rest.start}..{rest.end - 1}; {total} frames in all")


if __name__ == "__main__":
    main()
