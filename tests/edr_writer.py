"""Child process of the kill-at-random test: commit a locked deployment record, say so, then
keep recording non-deployment events into the other slots until killed."""

import sys

from firmware_model.edr.record import FLAG_COMPLETE, FLAG_DEPLOYMENT, FLAG_LOCKED, EventRecord
from firmware_model.edr.recorder import choose_slot
from firmware_model.edr.storage import EdrStore

path = sys.argv[1]
# the kill is a process death, the page cache survives it; 0.5 ms per page as flash programs
store = EdrStore(path, fsync=False, page_program_s=0.0005)
if not any(s.record is not None and s.record.has(FLAG_LOCKED) for s in store.slots()):
    locked = EventRecord(
        event_id=1,
        flags=FLAG_LOCKED | FLAG_DEPLOYMENT | FLAG_COMPLETE,
        t_first=34,
        dv_long_dkmh=[10 * i for i in range(26)],
        max_dv_long_dkmh=250,
        precrash_speed=[4800] * 11,
        precrash_accel=[30] * 11,
        precrash_brake=[0] * 11,
    )
    store.write_record(0, locked)
print("ready", flush=True)
h = store.header()
n = h.events_seen + 2
while True:
    h = store.header()
    h.events_seen += 1
    store.write_header(h)
    rec = EventRecord(
        event_id=n,
        flags=FLAG_COMPLETE,
        dv_long_dkmh=[n % 300] * 26,
        max_dv_long_dkmh=n % 300,
        precrash_speed=[n % 10000] * 201,
        precrash_accel=[1] * 201,
        precrash_brake=[1] * 201,
    )
    slot, _ = choose_slot(store.slots(), False)
    store.write_record(slot, rec)
    n += 1
