"""The event data recorder (49 CFR Part 563, UN R160 option) and its crash-proof storage."""

from .record import EventRecord
from .recorder import Recorder, choose_slot
from .storage import EdrStore

__all__ = ["EdrStore", "EventRecord", "Recorder", "choose_slot"]
