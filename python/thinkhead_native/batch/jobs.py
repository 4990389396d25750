"""The jobs file: one JSON object a line, checked and resolved on the client before anything runs.

    {"id": "hello", "text": "Bin blue at f two now.", "outputs": ["mp4", "glb"]}
    {"timing": "utt.seg", "audio": "utt.wav", "outputs": ["mp4"], "face": "mask", "size": "320x240"}
    {"audio": "me.wav", "transcript": "what I said", "options": {"selection": "dp"}}

A job's source is `text` (synthesised), `timing` + `audio` (its own phone timing and sound)
or `audio` + `transcript` (a recording, force-aligned). `outputs` (default ["mp4"]) are any of
OUTPUTS. `fps`, `size`, `face`, `texture`, `voice`, `tts` and `options` (GeneratorOptions
fields) override the batch's defaults. Paths are relative to the jobs file. The client reads
the input files (hashing them now, reading them again when the job is sent) and sends their
bytes with the job, so workers need no shared file system.

A job's `hash` covers everything that decides its outputs (the resolved settings and the
bytes of its input files); its `id` is the line's `id` or, without one, the hash. The
outputs are named after the id (OUTDIR/<id>.mp4, ...).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..cli import frame_rate, video_size
from ..errors import InputError
from ..head import DEFAULT_FACE, FACES
from ..motion.generator import GeneratorOptions, options_from

#: What a job can ask for: the video and the exports of `run` (file name of each, after the id).
OUTPUTS = {
    "mp4": ".mp4",
    "glb": ".glb",
    "fap": ".fap",
    "blendshapes": ".blendshapes.csv",
    "csv": ".csv",
}
SOURCES = ("text", "timing", "audio", "transcript")
SETTINGS = ("fps", "size", "face", "texture", "voice", "tts")
KEYS = {"id", "outputs", "options", *SOURCES, *SETTINGS}
ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


@dataclass
class Defaults:
    """The batch's settings that a job does not give (the command's flags)."""

    fps: float = 25.0
    size: tuple = (640, 480)
    face: str = DEFAULT_FACE
    texture: bool = True
    voice: str | None = None  # None: kal for Festival, en for espeak
    tts: str = "festival"
    options: GeneratorOptions = field(default_factory=GeneratorOptions)


@dataclass
class Job:
    """One resolved job: what a worker needs (`spec`, `inputs`) and what the client keeps."""

    id: str
    hash: str
    line: int
    spec: dict  # JSON-able: source kind, text, settings, generator options, outputs
    inputs: dict  # input name ("timing", "audio") -> its file (read again when the job is sent)

    def read_inputs(self) -> dict[str, bytes]:
        """{input name: the file's bytes}, read when the job is submitted (a long batch does not
        hold every job's sound at once); a file changed since the jobs were read is an error."""
        data = {}
        for key, path in self.inputs.items():
            try:
                data[key] = Path(path).read_bytes()
            except OSError as exc:
                raise InputError(f"{path}: cannot read the job's {key}: {exc.strerror or exc}") from None
        if input_digest(data) != self.spec.get("inputs_sha256"):
            raise InputError(f"the {' and '.join(self.inputs)} of job {self.id} changed since the jobs file was read")
        return data

    @property
    def outputs(self) -> list[str]:
        return list(self.spec["outputs"])

    def output_names(self) -> dict[str, str]:
        """{output kind: file name in OUTDIR} (the csv export also writes <id>.pcs.csv)."""
        names = {k: self.id + OUTPUTS[k] for k in self.outputs}
        if "csv" in names:
            names["pcs_csv"] = self.id + ".pcs.csv"
        return names


@dataclass
class BadLine:
    """A line that is not a job: recorded in the manifest as an error, the batch goes on."""

    id: str
    line: int
    error: str


def _setting(where: str, key: str, value, defaults: Defaults):
    def typed(parse):
        try:
            return parse(str(value))
        except argparse.ArgumentTypeError as exc:
            raise InputError(f"{where}: {key}: {exc}") from None

    if key == "fps":
        return typed(frame_rate)
    if key == "size":
        return list(typed(video_size))
    if key == "face":
        if value not in FACES:
            raise InputError(f"{where}: face must be one of {', '.join(FACES)}, got {value!r}")
        return value
    if key == "texture":
        if not isinstance(value, bool):
            raise InputError(f"{where}: texture must be true or false, got {value!r}")
        return value
    if key == "tts":
        if value not in ("festival", "espeak"):
            raise InputError(f"{where}: tts must be festival or espeak, got {value!r}")
        return value
    if not isinstance(value, str) or not value:  # voice
        raise InputError(f"{where}: {key} must be a non-empty string, got {value!r}")
    return value


def _read_input(where: str, key: str, value, base: Path) -> tuple[Path, bytes]:
    if not isinstance(value, str) or not value:
        raise InputError(f"{where}: {key} must be a file path, got {value!r}")
    path = (base / value).resolve()
    try:
        return path, path.read_bytes()
    except OSError as exc:
        raise InputError(f"{where}: {key}: cannot read {path}: {exc.strerror or exc}") from None


def input_digest(data: dict[str, bytes]) -> str:
    """The SHA-256 of a job's input files (their names in the job and their bytes)."""
    digest = hashlib.sha256()
    for key in sorted(data):
        digest.update(key.encode() + hashlib.sha256(data[key]).digest())
    return digest.hexdigest()


def parse_job(obj, where: str, line: int, base: Path, defaults: Defaults) -> Job:
    """One job from a parsed line; `where` ("FILE:LINE") starts every error."""
    if not isinstance(obj, dict):
        raise InputError(f"{where}: expected a JSON object (a job), got {type(obj).__name__}")
    unknown = sorted(set(obj) - KEYS)
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)}; a job has {', '.join(sorted(KEYS))}")
    given = {k for k in SOURCES if k in obj}
    kinds = {
        frozenset({"text"}): "text",
        frozenset({"timing", "audio"}): "timing",
        frozenset({"audio", "transcript"}): "recording",
    }
    kind = kinds.get(frozenset(given))
    if kind is None:
        got = ", ".join(sorted(given)) or "none"
        raise InputError(f"{where}: a job needs text, timing + audio, or audio + transcript (got {got})")
    spec: dict = {"source": kind}
    inputs: dict = {}
    contents: dict = {}
    for key in ("text", "transcript"):
        if key in obj:
            if not isinstance(obj[key], str) or not obj[key].strip():
                raise InputError(f"{where}: {key} must be a non-empty string")
            spec[key] = obj[key]
    for key in ("timing", "audio"):
        if key in obj:
            path, contents[key] = _read_input(where, key, obj[key], base)
            spec[f"{key}_name"] = path.name
            inputs[key] = path
    outputs = obj.get("outputs", ["mp4"])
    if isinstance(outputs, str):
        outputs = [outputs]
    if not isinstance(outputs, list) or not outputs or any(o not in OUTPUTS for o in outputs):
        raise InputError(f"{where}: outputs must be a list of {', '.join(OUTPUTS)}, got {obj.get('outputs')!r}")
    spec["outputs"] = sorted(set(outputs), key=list(OUTPUTS).index)
    for key in SETTINGS:
        value = obj[key] if key in obj else getattr(defaults, key)
        if key == "size" and key not in obj:
            value = "x".join(str(v) for v in value)
        spec[key] = None if value is None else _setting(where, key, value, defaults)
    if spec["voice"] is None:
        spec["voice"] = "kal" if spec["tts"] == "festival" else "en"
    changes = obj.get("options", {})
    if not isinstance(changes, dict):
        raise InputError(f"{where}: options must be an object of generator options, got {changes!r}")
    try:
        options = options_from(defaults.options, **changes)
    except InputError as exc:
        raise InputError(f"{where}: options: {exc}") from None
    spec["options"] = options.to_dict()
    if contents:
        spec["inputs_sha256"] = input_digest(contents)
    job_hash = hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:20]
    job_id = obj.get("id", job_hash)
    if not isinstance(job_id, str) or not ID_PATTERN.fullmatch(job_id):
        raise InputError(
            f"{where}: id must be 1-100 letters, digits, '.', '_' or '-', starting with a letter or digit; "
            f"got {job_id!r}"
        )
    return Job(job_id, job_hash, line, spec, inputs)


def read_jobs(path, defaults: Defaults | None = None) -> tuple[list[Job], list[BadLine]]:
    """Every job of a JSONL file, and the lines that are not jobs (each with its one-line error).

    Blank lines and lines starting with # are skipped. Two lines with the same id but different
    jobs: the later one is a bad line; the very same job twice is run once."""
    path = Path(path)
    defaults = defaults or Defaults()
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the jobs file: {exc.strerror or exc}") from None
    jobs: dict[str, Job] = {}
    bad: list[BadLine] = []
    for n, raw in enumerate(text.splitlines(), 1):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        where = f"{path}:{n}"
        obj = None
        try:
            try:
                obj = json.loads(raw)
            except json.JSONDecodeError as exc:
                raise InputError(f"{where}: not JSON ({exc.msg}, column {exc.colno})") from None
            job = parse_job(obj, where, n, path.parent, defaults)
        except InputError as exc:
            given = obj.get("id") if isinstance(obj, dict) else None
            bid = given if isinstance(given, str) and ID_PATTERN.fullmatch(given) else f"line{n}"
            bad.append(BadLine(bid, n, str(exc)))
            continue
        seen = jobs.get(job.id)
        if seen is not None:
            if seen.hash != job.hash:
                bad.append(BadLine(f"line{n}", n, f"{where}: id {job.id!r} is already the job of line {seen.line}"))
            continue
        jobs[job.id] = job
    return list(jobs.values()), bad
