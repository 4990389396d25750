"""Rewrite the schema section of docs/protocol.md from thinkhead_native.serve.protocol.SCHEMAS.

    .venv/bin/python scripts/protocol_doc.py

Everything from the "### Client to server" heading on is regenerated; the text above it is kept.
tests/test_serve.py fails while the page shows other schemas than the code's.
"""

from __future__ import annotations

import json
from pathlib import Path

from thinkhead_native.serve import protocol

DOC = Path(__file__).resolve().parents[1] / "docs" / "protocol.md"
MARK = "\n### Client to server\n"


def main() -> None:
    text = DOC.read_text()
    head = text.split(MARK)[0] if MARK in text else text
    out = [head.rstrip("\n") + "\n"]
    for direction, title in (("client", "Client to server"), ("server", "Server to client")):
        out.append(f"\n### {title}\n")
        for kind, schema in protocol.SCHEMAS[direction].items():
            out.append(f"\n#### `{kind}`\n\n```json\n{json.dumps(schema, indent=2)}\n```\n")
    DOC.write_text("".join(out))


if __name__ == "__main__":
    main()
