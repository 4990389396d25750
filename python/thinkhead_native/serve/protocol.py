"""The streaming protocol, version 1: one JSON object per WebSocket text message.

Every message has a "type"; `SCHEMAS` holds the JSON schema of each (docs/protocol.md prints
them; the tests validate every message the server sends against its schema). Client messages
are checked here by `parse_client_message`, which turns anything malformed into a
`ProtocolError` (code + one line): the session answers it with an "error" message and goes on.
Nothing a client sends is used as a path, a command or Scheme: text goes to the TTS as a string
(speech/tts.py cleans it to printable ASCII and passes it to Festival as a datum), phones are
looked up in the canonical phone set, numbers are range-checked.
"""

from __future__ import annotations

import base64
import json
import math
from dataclasses import dataclass

from .. import phones as phone_set
from ..errors import InputError
from ..speech.tts import MAX_TEXT_CHARS

PROTOCOL_VERSION = 1
#: What a frame can carry, asked for per session ("hello") or per utterance ("say").
MOTION_KINDS = ("arkit", "pcs")
DEFAULT_MOTION = ("arkit",)
FPS_RANGE = (5.0, 60.0)
MAX_ID_CHARS = 64
MAX_PHONES = 5000
MAX_TIMING_S = 600.0
#: Bytes of one client message (a text of MAX_TEXT_CHARS characters fits with room for JSON escapes).
MAX_MESSAGE_BYTES = 256 * 1024


class ProtocolError(Exception):
    """A client message the server cannot use: `code` (machine-readable) and a one-line message."""

    def __init__(self, code: str, message: str, id: str | None = None):
        super().__init__(message)
        self.code, self.message, self.id = code, message, id


@dataclass(frozen=True)
class Hello:
    motion: tuple[str, ...] | None
    fps: float | None


@dataclass(frozen=True)
class Say:
    id: str
    text: str
    motion: tuple[str, ...] | None


@dataclass(frozen=True)
class Timing:
    id: str
    phones: tuple[tuple[str, float, float], ...]
    motion: tuple[str, ...] | None


@dataclass(frozen=True)
class Stop:
    id: str | None


@dataclass(frozen=True)
class Ping:
    nonce: str | None


def _obj(props: dict, required: list[str], extra: bool = False) -> dict:
    return {"type": "object", "properties": props, "required": required, "additionalProperties": extra}


_ID = {"type": "string", "minLength": 1, "maxLength": MAX_ID_CHARS}
_MOTION = {"type": "array", "items": {"enum": list(MOTION_KINDS)}, "uniqueItems": True}
_NUM = {"type": "number"}
_NUMS = {"type": "array", "items": _NUM}


def _type(name: str) -> dict:
    return {"const": name}


#: The JSON schema of every message, by direction and type (draft 2020-12).
SCHEMAS: dict[str, dict[str, dict]] = {
    "client": {
        "hello": _obj(
            {
                "type": _type("hello"),
                "version": {"const": PROTOCOL_VERSION},
                "motion": _MOTION,
                "fps": {"type": "number", "minimum": FPS_RANGE[0], "maximum": FPS_RANGE[1]},
            },
            ["type", "version"],
        ),
        "say": _obj(
            {
                "type": _type("say"),
                "id": _ID,
                "text": {"type": "string", "minLength": 1, "maxLength": MAX_TEXT_CHARS},
                "motion": _MOTION,
            },
            ["type", "id", "text"],
        ),
        "timing": _obj(
            {
                "type": _type("timing"),
                "id": _ID,
                "phones": {
                    "type": "array",
                    "minItems": 1,
                    "maxItems": MAX_PHONES,
                    "items": {
                        "type": "array",
                        "prefixItems": [{"type": "string", "maxLength": 8}, _NUM, _NUM],
                        "minItems": 3,
                        "maxItems": 3,
                    },
                },
                "motion": _MOTION,
            },
            ["type", "id", "phones"],
        ),
        "stop": _obj({"type": _type("stop"), "id": _ID}, ["type"]),
        "ping": _obj({"type": _type("ping"), "nonce": {"type": "string", "maxLength": MAX_ID_CHARS}}, ["type"]),
    },
    "server": {
        "ready": _obj(
            {
                "type": _type("ready"),
                "version": {"const": PROTOCOL_VERSION},
                "server": {"type": "string"},
                "session": {"type": "string"},
                "fps": _NUM,
                "motion": _MOTION,
                "pcs": {"type": "integer"},
                "arkit": {"type": "array", "items": {"type": "string"}},
                "limits": {"type": "object"},
            },
            ["type", "version", "server", "session", "fps", "motion", "pcs", "arkit", "limits"],
        ),
        "sentence": _obj(
            {
                "type": _type("sentence"),
                "id": _ID,
                "index": {"type": "integer", "minimum": 0},
                "offset_s": _NUM,
                "duration_s": _NUM,
                "text": {"type": ["string", "null"]},
                "words": {"type": "array", "items": {"type": "string"}},
                "word_times": {
                    "type": "array",
                    "items": _obj({"word": {"type": "string"}, "start": _NUM, "end": _NUM}, ["word", "start", "end"]),
                },
                "phones": {
                    "type": "array",
                    "items": _obj(
                        {"phone": {"type": "string"}, "viseme": {"type": "string"}, "start": _NUM, "end": _NUM},
                        ["phone", "viseme", "start", "end"],
                    ),
                },
                "rate": {"type": ["integer", "null"]},
                "frames": {"type": "integer", "minimum": 0},
            },
            [
                "type",
                "id",
                "index",
                "offset_s",
                "duration_s",
                "text",
                "words",
                "word_times",
                "phones",
                "rate",
                "frames",
            ],
        ),
        "audio": _obj(
            {
                "type": _type("audio"),
                "id": _ID,
                "index": {"type": "integer", "minimum": 0},
                "start_s": _NUM,
                "rate": {"type": "integer"},
                "encoding": {"const": "pcm_s16le"},
                "samples": {"type": "integer", "minimum": 0},
                "data": {"type": "string", "contentEncoding": "base64"},
            },
            ["type", "id", "index", "start_s", "rate", "encoding", "samples", "data"],
        ),
        "frames": _obj(
            {
                "type": _type("frames"),
                "id": _ID,
                "index": {"type": "integer", "minimum": 0},
                "fps": _NUM,
                "first": {"type": "integer", "minimum": 0},
                "frames": {
                    "type": "array",
                    "items": _obj(
                        {
                            "t": _NUM,
                            "arkit": {"type": "array", "items": {"type": "number", "minimum": 0, "maximum": 1}},
                            "pcs": _NUMS,
                            "head": {"type": "array", "items": _NUM, "minItems": 6, "maxItems": 6},
                            "blink": {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 2},
                            "gaze": {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 2},
                        },
                        ["t", "head", "blink", "gaze"],
                    ),
                },
            },
            ["type", "id", "index", "fps", "first", "frames"],
        ),
        "end": _obj(
            {
                "type": _type("end"),
                "id": _ID,
                "reason": {"enum": ["done", "stopped", "error"]},
                "sentences": {"type": "integer", "minimum": 0},
                "duration_s": _NUM,
            },
            ["type", "id", "reason", "sentences", "duration_s"],
        ),
        "error": _obj(
            {
                "type": _type("error"),
                "code": {
                    "enum": ["bad_json", "bad_message", "too_large", "rate_limited", "busy", "bad_input", "internal"]
                },
                "message": {"type": "string"},
                "id": {"type": ["string", "null"]},
            },
            ["type", "code", "message", "id"],
        ),
        "pong": _obj({"type": _type("pong"), "nonce": {"type": ["string", "null"]}}, ["type", "nonce"]),
    },
}


def _string(msg: dict, key: str, max_chars: int, what: str, required: bool = True) -> str | None:
    v = msg.get(key)
    if v is None and not required:
        return None
    if not isinstance(v, str) or not v:
        raise ProtocolError("bad_message", f"{what}: '{key}' must be a non-empty string")
    if len(v) > max_chars:
        raise ProtocolError("bad_message", f"{what}: '{key}' is longer than {max_chars} characters")
    return v


def _motion(msg: dict, what: str) -> tuple[str, ...] | None:
    v = msg.get("motion")
    if v is None:
        return None
    if not isinstance(v, list) or not all(isinstance(k, str) for k in v) or len(set(v)) != len(v):
        raise ProtocolError("bad_message", f"{what}: 'motion' must be a list of distinct names")
    bad = [k for k in v if k not in MOTION_KINDS]
    if bad:
        raise ProtocolError("bad_message", f"{what}: unknown motion {bad[0]!r} (expected {', '.join(MOTION_KINDS)})")
    return tuple(v)


def _number(v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ProtocolError("bad_message", f"{what} must be a finite number")
    return float(v)


def _check_keys(msg: dict, kind: str) -> None:
    allowed = SCHEMAS["client"][kind]["properties"]
    extra = sorted(set(msg) - set(allowed))
    if extra:
        raise ProtocolError("bad_message", f"{kind}: unknown field {extra[0]!r}")


def parse_client_message(raw) -> Hello | Say | Timing | Stop | Ping:
    """One client message (str or bytes) -> its typed form, or ProtocolError."""
    if isinstance(raw, (bytes, bytearray, memoryview)):
        raise ProtocolError("bad_message", "binary messages are not part of the protocol; send JSON text")
    if len(raw) > MAX_MESSAGE_BYTES:
        raise ProtocolError("too_large", f"message longer than {MAX_MESSAGE_BYTES} bytes")
    try:
        msg = json.loads(raw)
    except (ValueError, RecursionError) as exc:
        raise ProtocolError("bad_json", f"not JSON: {str(exc)[:120]}") from None
    if not isinstance(msg, dict):
        raise ProtocolError("bad_message", "a message must be a JSON object")
    kind = msg.get("type")
    if kind not in SCHEMAS["client"]:
        shown = repr(kind)[:40]
        raise ProtocolError("bad_message", f"unknown message type {shown} (expected {', '.join(SCHEMAS['client'])})")
    _check_keys(msg, kind)
    raw_id = msg.get("id")
    uid = raw_id if isinstance(raw_id, str) and len(raw_id) <= MAX_ID_CHARS else None
    try:
        if kind == "hello":
            if msg.get("version") != PROTOCOL_VERSION:
                raise ProtocolError("bad_message", f"hello: this server speaks protocol version {PROTOCOL_VERSION}")
            fps = None
            if "fps" in msg:
                fps = _number(msg["fps"], "hello: 'fps'")
                if not FPS_RANGE[0] <= fps <= FPS_RANGE[1]:
                    raise ProtocolError("bad_message", f"hello: 'fps' must be in {FPS_RANGE[0]:g}..{FPS_RANGE[1]:g}")
            return Hello(_motion(msg, "hello"), fps)
        if kind == "say":
            uid = _string(msg, "id", MAX_ID_CHARS, "say")
            text = _string(msg, "text", MAX_TEXT_CHARS, "say")
            assert uid is not None and text is not None
            return Say(uid, text, _motion(msg, "say"))
        if kind == "timing":
            uid = _string(msg, "id", MAX_ID_CHARS, "timing")
            assert uid is not None
            return Timing(uid, _phones(msg.get("phones")), _motion(msg, "timing"))
        if kind == "stop":
            return Stop(_string(msg, "id", MAX_ID_CHARS, "stop", required=False))
        return Ping(_string(msg, "nonce", MAX_ID_CHARS, "ping", required=False))
    except ProtocolError as exc:
        exc.id = exc.id or uid
        raise


def _phones(v) -> tuple[tuple[str, float, float], ...]:
    if not isinstance(v, list) or not v:
        raise ProtocolError("bad_message", "timing: 'phones' must be a non-empty list of [phone, start_s, end_s]")
    if len(v) > MAX_PHONES:
        raise ProtocolError("bad_message", f"timing: more than {MAX_PHONES} phones")
    out = []
    for i, seg in enumerate(v):
        if not isinstance(seg, list) or len(seg) != 3 or not isinstance(seg[0], str) or len(seg[0]) > 8:
            raise ProtocolError("bad_message", f"timing: phone {i + 1} must be [phone, start_s, end_s]")
        name = seg[0]
        try:
            name = phone_set.canonical(name)
        except InputError:
            raise ProtocolError("bad_input", f"timing: phone {i + 1}: unknown phone {seg[0]!r}") from None
        start, end = _number(seg[1], f"timing: phone {i + 1} start"), _number(seg[2], f"timing: phone {i + 1} end")
        if not 0 <= start <= end <= MAX_TIMING_S:
            raise ProtocolError("bad_input", f"timing: phone {i + 1}: need 0 <= start <= end <= {MAX_TIMING_S:g} s")
        out.append((name, start, end))
    return tuple(out)


# -- server messages --------------------------------------------------------------------------------
def dumps(msg: dict) -> str:
    return json.dumps(msg, separators=(",", ":"), allow_nan=False)


def error(code: str, message: str, id: str | None = None) -> dict:
    return {"type": "error", "code": code, "message": message, "id": id}


def audio(id: str, index: int, start_s: float, rate: int, pcm: bytes) -> dict:
    return {
        "type": "audio",
        "id": id,
        "index": index,
        "start_s": round(start_s, 6),
        "rate": int(rate),
        "encoding": "pcm_s16le",
        "samples": len(pcm) // 2,
        "data": base64.b64encode(pcm).decode("ascii"),
    }


def decode_audio(msg: dict) -> bytes:
    return base64.b64decode(msg["data"])
