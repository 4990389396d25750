"""The streaming server and its browser viewer.

- `protocol`: the messages (version, JSON schemas, parsing of client messages);
- `worker`: the one warm TalkingHead behind a single worker thread;
- `session`: one connection (bounded queues, barge-in, limits);
- `server`: `HeadServer` (WebSocket + the page's files on one port);
- `viewer_mesh`: the head and its PC morph targets as one binary for WebGL;
- `client`: `Client`, a small asyncio client (used by the tests and the benchmark);
- `cdp`: a minimal Chrome DevTools Protocol client (the browser test);
- ``python -m thinkhead_native.serve`` (`__main__`): the command. See docs/protocol.md.
"""
