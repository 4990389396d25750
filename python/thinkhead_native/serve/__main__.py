"""A WebSocket server of the warm talking head, and a browser page that plays it.

    python -m thinkhead_native.serve [--host 127.0.0.1] [--port 8765] [--token T]

Clients send text (or phone timing) and get, sentence by sentence as it is made, the speech
(16-bit PCM), timestamped motion frames (ARKit weights, head pose, or PCs), phones, visemes and
words, and an end marker; "stop" interrupts. Open http://HOST:PORT/ for the viewer (WebGL2).
The protocol: docs/protocol.md. Bound to anything but loopback, the server needs --token.
"""

from __future__ import annotations

import argparse
import sys

from ..cli import ArgumentParser, main_guard


def parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="python -m thinkhead_native.serve",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1, loopback)")
    p.add_argument("--port", type=int, default=8765, help="port (default 8765; 0: any free port)")
    p.add_argument("--token", default=None, help="secret clients must send (required off loopback)")
    p.add_argument("--fps", type=float, default=25.0, help="default frames per second of the motion (default 25)")
    p.add_argument("--voice", default="kal", choices=("kal", "slt"), help="Festival voice (default kal)")
    p.add_argument("--max-sessions", type=int, default=64, help="concurrent sessions (default 64)")
    p.add_argument(
        "--life", default="on", metavar="on|off|blink,gaze,head", help="blinks, gaze and head motion (default on)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the blinks, gaze and head motion (default 0)")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    return p


@main_guard
def main(argv=None) -> int:
    args = parser().parse_args(argv)
    # Imported inside the guard (numpy, scipy and the C++ core take a moment): Ctrl-C is one line.
    import asyncio
    import logging

    from ..errors import InputError, UsageError
    from ..motion.life_generator import LifeOptions, parse_life
    from . import protocol
    from .server import HeadServer, ServerConfig, check_bind

    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port must be 0..65535, got {args.port}")
    lo, hi = protocol.FPS_RANGE
    if not lo <= args.fps <= hi:
        raise UsageError(f"--fps must be in {lo:g}..{hi:g}, got {args.fps:g}")
    if args.max_sessions < 1:
        raise UsageError("--max-sessions must be at least 1")
    try:
        check_bind(args.host, args.token)
    except InputError as exc:
        raise UsageError(str(exc)) from None
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO, format="%(message)s")
    try:
        life = LifeOptions(seed=args.seed, **parse_life(args.life))
    except InputError as exc:
        raise UsageError(str(exc)) from None
    config = ServerConfig(args.host, args.port, args.token, args.fps, args.max_sessions, voice=args.voice, life=life)

    async def run():
        server = await HeadServer(config).start()
        host = f"[{args.host}]" if ":" in args.host else args.host
        # The first line of standard output: tests and scripts read the port from it.
        print(f"listening on http://{host}:{server.port}/ (WebSocket /ws)", flush=True)
        try:
            await server.serve_forever()
        finally:
            await server.close()

    try:
        asyncio.run(run())
    except asyncio.CancelledError:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
