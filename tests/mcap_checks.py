"""Shared test check: every message of a recording validates against its channel's JSON Schema."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import jsonschema

from offboard.recording import McapRecording


def validate_recording(path: Path | str, *, monotonic_log_time: bool = False) -> tuple[Counter[str], McapRecording]:
    """Validate every message of *path*; return the message count per topic and the opened recording.

    With *monotonic_log_time*, also assert that log times never go backwards (one clock).
    """
    rec = McapRecording(path)
    counts: Counter[str] = Counter()
    validators: dict[str, jsonschema.Draft202012Validator] = {}
    last_log = -1
    for m in rec.messages():
        if m.topic not in validators:
            schema = rec.schema_of(m.topic)
            assert schema is not None, m.topic
            validators[m.topic] = jsonschema.Draft202012Validator(schema)
        validators[m.topic].validate(m.data)
        counts[m.topic] += 1
        if monotonic_log_time:
            assert m.log_time_ns >= last_log, m.topic
            last_log = m.log_time_ns
    return counts, rec
