"""The deterministic node harness of the tests: it lives in the library (``can_replay.offline``),
which ``tools/hostile.py`` uses too."""

from can_replay.offline import CollectBus, Stream, feed, sample_msg, stream

__all__ = ["CollectBus", "Stream", "feed", "sample_msg", "stream"]
