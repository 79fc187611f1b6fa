"""MCAP flight recording (JSON + JSON Schema on every channel) and its reader."""

from offboard.recording.reader import LogError, McapRecording, RecordedMessage
from offboard.recording.writer import Recorder

__all__ = ["LogError", "McapRecording", "RecordedMessage", "Recorder"]
