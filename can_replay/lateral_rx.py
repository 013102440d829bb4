"""The lateral module on the CAN node: its variant coding, its LAT_SAMPLE and DOOR_SAMPLE frames
aligned to the central stream by sample counter, and the lateral engine stepped beside the
frontal one.

The node (``can_replay.node``) owns the sample stream; this module owns what the lateral paths
need from it, with the upfront satellite's rules (``node`` docstring) carried over:

* **Variant coding**: VEHICLE_STATE's ``LateralYFitted``, ``CentralZFitted``,
  ``SideLeftFitted``, ``SideRightFitted``, ``GyroFitted``, ``DoorLeftFitted``,
  ``DoorRightFitted``. The lateral module runs when a side satellite, the gyro or a door
  sensor is coded (``lateral_active``), as ``acu run`` runs it when the pulse has one
  (``firmware_model.runner.lateral_streams``); an uncoded channel is fed as that function
  feeds an absent one (0 counts, present), so the two agree sample for sample.
* **Frames**: one LAT_SAMPLE per sample carries Z, gyro and both satellites with the central
  stream's sample counter modulo 256. A checked frame (length, CRC) is kept by sample counter,
  from the next central sample to feed up to ``LAT_AHEAD`` ahead (``lat_late`` behind it,
  ``lat_outliers`` beyond; within that window the 8-bit counter is unambiguous). Before the
  central stream is synchronised the frames are kept by their 8-bit counter and placed when the
  stream's first counter is known. Its E2E counter is the sample counter's low nibble: a frame
  cannot carry an alive counter inconsistent with its sample, so a stale, replayed or forged
  counter shows as a late, out-of-window or conflicting sample.
* **Door frames**: one DOOR_SAMPLE per sample carries both door pressure sensors, by the same
  rules with counts of their own (``door_*``): a missing door sample is missing on the coded
  doors only, a missing LAT_SAMPLE on the other coded channels only. Without a door coded,
  door frames are counted (``door_unexpected``) and ignored.
* **SecOC** (the node has a key): the lateral samples come only from LAT_SAMPLES_FD_AUTH
  (``codec``, ``secoc``: 6 samples, 16-bit sample counter, E2E profile 5, freshness value,
  truncated CMAC), each sample placed by its 16-bit counter in the same window once the node
  has checked the frame's CRC, MAC (``mac_errors``) and freshness (``freshness_errors``, its own
  ordering). A plain LAT_SAMPLE is counted (``lat_unauthenticated``) and dropped, as is an
  authenticated lateral frame that reaches a node without a key. The door samples likewise come
  only from DOOR_SAMPLES_FD_AUTH (12 samples, its own freshness ordering; a plain DOOR_SAMPLE
  counted ``door_unauthenticated`` and dropped). A dropped frame's samples are missing
  samples, by the rules below.
* **Feeding**: with the central sample of counter c goes the lateral sample of c; none there
  (lost, corrupt, late, out of window, unauthenticated, a bad MAC, stale), or two payloads for c
  (``lat_conflicts``): every coded lateral channel's sample is missing (the front ends' timeout
  after two in a row latches the channel's fault, and a faulted channel never fires anything);
  a value outside its channel's code range (``lat_range_errors``): that channel's sample is
  missing.

Without a key the lateral frames are E2E-protected only, as the central ones are. With one,
every input of the lateral paths is authenticated: the central Y (ACC_SAMPLES_FD_AUTH), Z,
gyro and satellites (LAT_SAMPLES_FD_AUTH) and the doors (DOOR_SAMPLES_FD_AUTH); a forger can
at most withhold samples, which faults the channel and fires nothing.
"""

from __future__ import annotations

import logging

from firmware_model.lateral import LATERAL_OUTPUTS, LateralEngine, LateralIntCal
from firmware_model.lateral.engine import CHANNELS

from .codec import DOOR_FRAME_CHANNELS, LAT_FRAME_CHANNELS, DoorFrame, LatFrame

log = logging.getLogger(__name__)

RING = 64  # samples kept by counter & 63 (the node's RECENT)
# lateral samples kept ahead of the next central sample to feed: as the upfront satellite's
# (a held CAN FD frame of 14 samples and the next frame's samples arriving before it)
LAT_AHEAD = 48
# Before sync, frames older than this many arrivals are stale (half the 8-bit counter's span:
# within it a counter names one sample)
PRESYNC_AGE = 128
# VEHICLE_STATE's coding bit of each lateral channel (CHANNELS order)
CODING_SIGNALS = {
    "y": "LateralYFitted",
    "z": "CentralZFitted",
    "sat_left": "SideLeftFitted",
    "sat_right": "SideRightFitted",
    "gyro": "GyroFitted",
    "door_left": "DoorLeftFitted",
    "door_right": "DoorRightFitted",
}
# ACU_STATUS's fault bit of each lateral channel; both doors share one (the frame had one bit
# left), which says a door sensor faulted: which one, the EDR and the DTC say
FAULT_SIGNALS = {
    "y": "LatYFault",
    "z": "LatZFault",
    "sat_left": "SideLeftFault",
    "sat_right": "SideRightFault",
    "gyro": "GyroFault",
    "door_left": "DoorFault",
    "door_right": "DoorFault",
}
FRAME_CHANNELS = LAT_FRAME_CHANNELS  # LatFrame's z, p, sl, sr
ROLL_DIRECTIONS = {None: 0, "right": 1, "left": 2}  # ACU_DEPLOY_LAT.RollDirection
_FRAME_COUNTS = (
    "frames",
    "crc_errors",
    "range_errors",
    "late",
    "outliers",
    "repeated",
    "conflicts",
    "missing",
    "unexpected",
    "unauthenticated",
)
COUNTS = tuple(f"{pre}_{n}" for pre in ("lat", "door") for n in _FRAME_COUNTS)


def lateral_active(fitted: dict[str, bool]) -> bool:
    """The lateral module has something to decide on: a side satellite, the gyro or a door
    pressure sensor."""
    return any(bool(fitted.get(c)) for c in ("sat_left", "sat_right", "gyro", *DOOR_FRAME_CHANNELS))


def coding_from_vehicle(decoded: dict) -> dict[str, bool]:
    """The lateral coding a decoded VEHICLE_STATE carries (absent signals: not fitted)."""
    return {c: bool(int(decoded.get(sig, 0))) for c, sig in CODING_SIGNALS.items()}


def coding_signals(fitted: dict[str, bool] | None) -> dict[str, int]:
    """VEHICLE_STATE signals coding ``fitted`` (None: no lateral module)."""
    fitted = fitted or {}
    return {sig: int(bool(fitted.get(c, False))) for c, sig in CODING_SIGNALS.items()}


def fault_signals(mask: int) -> dict[str, int]:
    """ACU_STATUS's lateral fault signals for ``LateralLink.fault_mask()``'s bits."""
    out = dict.fromkeys(FAULT_SIGNALS.values(), 0)
    for i, c in enumerate(CHANNELS):
        out[FAULT_SIGNALS[c]] |= (mask >> i) & 1
    return out


class _Aligner:
    """One satellite frame's samples kept by sample counter until their central sample is fed:
    from the next central sample to feed up to LAT_AHEAD ahead, or before sync by the 8-bit
    counter (LAT_SAMPLE's rules, for LAT_SAMPLE and DOOR_SAMPLE alike). Counts go to
    ``counts`` under ``prefix``_late, _outliers, _repeated, _conflicts, _missing."""

    def __init__(self, counts: dict, prefix: str, width: int) -> None:
        self.counts = counts
        self.width = width
        self._late, self._outliers = f"{prefix}_late", f"{prefix}_outliers"
        self._repeated, self._conflicts = f"{prefix}_repeated", f"{prefix}_conflicts"
        self._missing = f"{prefix}_missing"
        # counter & 63 -> (counter, values, ok per value) of a sample not yet fed
        self._ring: list[tuple | None] = [None] * RING
        # before the central stream's first counter is known: counter & 0xFF -> the same
        self._presync: dict[int, tuple] = {}
        self._presync_n = 0  # frames kept before sync, counted (their age in arrivals)
        # frames that came behind or far ahead of the stream (counted late or outliers), or
        # while a jump waited to be confirmed, for a sender restart to take back
        # (``take_back_behind``): counter -> (values, ok per value, wide, the count incurred)
        self._behind: dict[int, tuple] = {}

    def on_sample(
        self,
        counter: int,
        vals: tuple,
        oks: tuple,
        ref: int | None,
        wide: bool,
        pending: bool = False,
    ) -> None:
        """``pending``: a jump of the central stream waits to be confirmed (a sender restart,
        say): the frame is also kept for ``take_back_behind``, whatever its place now."""
        if ref is None:
            # before sync a frame is known by its 8-bit counter only (a 16-bit one is placed
            # the same way: the central stream's first counter is not known yet): one that
            # arrived PRESYNC_AGE or more frames ago is another sample of the same counter
            # (the stream has wrapped), stale, and is replaced, never mistaken for this one
            c8 = counter & 0xFF
            n = self._presync_n
            self._presync_n = n + 1
            seen = self._presync.get(c8)
            if seen is None or n - seen[3] >= PRESYNC_AGE:
                self._presync[c8] = (c8, vals, oks, n)
            elif seen[1] != vals:  # two payloads for one sample: neither is used
                self.counts[self._conflicts] += 1
                self._presync[c8] = (c8, seen[1], (False,) * self.width, seen[3])
            else:
                self.counts[self._repeated] += 1
            return
        span = 0x10000 if wide else 0x100
        d = (counter - ref) & (span - 1)
        if d >= span // 2:
            d -= span
        if d < 0:  # its central sample was fed already (a late or replayed frame)
            self.counts[self._late] += 1
            self._keep(counter, vals, oks, wide, self._late)
            return
        if d >= LAT_AHEAD:
            self.counts[self._outliers] += 1
            self._keep(counter, vals, oks, wide, self._outliers)
            return
        if pending:
            self._keep(counter, vals, oks, wide, None)
        self._store((ref + d) & 0xFFFF, vals, oks)

    def _keep(self, counter: int, vals: tuple, oks: tuple, wide: bool, counted: str | None) -> None:
        """A frame a sender restart may take back, with the count its arrival incurred."""
        if len(self._behind) < RING or counter in self._behind:
            self._behind[counter] = (vals, oks, wide, counted)

    def _store(self, c: int, vals: tuple, oks: tuple) -> None:
        i = c & (RING - 1)
        slot = self._ring[i]
        if slot is not None and slot[0] == c:
            if slot[1] == vals:
                self.counts[self._repeated] += 1
            else:  # two payloads for one sample: neither is used
                self.counts[self._conflicts] += 1
                self._ring[i] = (c, slot[1], (False,) * self.width)
            return
        self._ring[i] = (c, vals, oks)

    def resolve_presync(self, head: int) -> None:
        newest = self._presync_n
        for c8, vals, oks, n in self._presync.values():
            if newest - n > PRESYNC_AGE:  # older than the last wrap of the counter: stale
                self.counts[self._late] += 1
                continue
            d = (c8 - head) & 0xFF
            if d >= 128:
                d -= 256
            if 0 <= d < LAT_AHEAD:
                self._store((head + d) & 0xFFFF, vals, oks)
            else:
                self.counts[self._late if d < 0 else self._outliers] += 1
        self._presync = {}
        self._presync_n = 0

    def take_back_behind(self, head: int) -> None:
        """A sender restart at ``head`` is confirmed: the frames that came behind the old
        stream within LAT_AHEAD of ``head`` are the new stream's (no longer late)."""
        behind, self._behind = self._behind, {}
        for counter, (vals, oks, wide, counted) in behind.items():
            span = 0x10000 if wide else 0x100
            d = (counter - head) & (span - 1)  # an 8-bit counter is placed by its low byte
            if d < LAT_AHEAD:
                if counted is not None:
                    self.counts[counted] -= 1  # not late, not an outlier: the new stream's
                c = (head + d) & 0xFFFF
                if not self.has(c):
                    self._store(c, vals, oks)

    def has(self, counter: int) -> bool:
        slot = self._ring[counter & (RING - 1)]
        return slot is not None and slot[0] == counter

    def take(self, counter: int) -> tuple[tuple, tuple]:
        """(values, ok per value) of sample ``counter``; none there, or two payloads for it:
        every value missing (counted)."""
        i = counter & (RING - 1)
        slot = self._ring[i]
        if slot is None or slot[0] != counter:
            self.counts[self._missing] += 1
            return (0,) * self.width, (False,) * self.width
        self._ring[i] = None
        if not any(slot[2]):  # two payloads for the sample: as good as none
            self.counts[self._missing] += 1
        return slot[1], slot[2]


class LateralLink:
    """The lateral engine and its frames on the node. Not thread-safe: the node's module thread
    owns it, as it owns the rest of the module's state. ``counts`` is the node's counter dict."""

    def __init__(self, lic: LateralIntCal | None, counts: dict, trace: bool = False) -> None:
        self.lic = lic
        self.counts = counts
        self.trace = trace
        self.fitted: dict[str, bool] = dict.fromkeys(CHANNELS, False)
        self.engine: LateralEngine | None = None
        self._doors = False
        self.reset_stream()

    @property
    def active(self) -> bool:
        return self.engine is not None

    # ---- coding and power ------------------------------------------------------------------
    def code(self, fitted: dict[str, bool], k: int) -> bool:
        """Take a coding (no sample fed yet): the engine is built for it with its sample index
        at ``k`` (the frontal engine's). False when it changes nothing."""
        fitted = {c: bool(fitted.get(c, False)) for c in CHANNELS}
        if fitted == self.fitted:
            return False
        self.fitted = fitted
        self._build(k)
        return True

    def _build(self, k: int) -> None:
        self.engine = None
        self._doors = False  # read per sample: kept, not recomputed
        if lateral_active(self.fitted):
            if self.lic is None:
                raise ValueError(
                    "VEHICLE_STATE codes lateral sensors but the module was given no lateral "
                    "calibration (an IntCalibration without lateral_cal)"
                )
            self.engine = LateralEngine(self.lic, self.fitted, trace=self.trace)
            self.engine.k = k
            self._doors = any(self.fitted[c] for c in DOOR_FRAME_CHANNELS)

    def power_up(self) -> None:
        """The module restarts: the engine starts again (the coding stays until a new one)."""
        self.reset_stream()
        self._build(0)

    @property
    def doors(self) -> bool:
        """A door pressure sensor is coded (and the module runs): DOOR_SAMPLE frames expected."""
        return self._doors

    def reset_stream(self) -> None:
        self.pending = False  # the node's: a central jump waits to be confirmed
        self._lat = _Aligner(self.counts, "lat", len(FRAME_CHANNELS))
        self._door = _Aligner(self.counts, "door", len(DOOR_FRAME_CHANNELS))

    # ---- frames ------------------------------------------------------------------------------
    def _checked(
        self, vals: tuple[int, ...], chans: tuple[str, ...], lims: tuple, count: str
    ) -> tuple[bool, ...]:
        oks = tuple(lo <= v <= hi for v, (lo, hi) in zip(vals, lims, strict=True))
        if not all(ok for ok, c in zip(oks, chans, strict=True) if self.fitted[c]):
            self.counts[count] += 1
        return oks

    def on_frame(self, f: LatFrame, ref: int | None, wide: bool = False) -> None:
        """A lateral sample whose frame checked (LAT_SAMPLE: CRC; LAT_SAMPLES_FD_AUTH: CRC,
        MAC and freshness, ``wide``: its counter has 16 bits); ``ref`` is the next central
        sample to feed (None before the stream is synchronised)."""
        if not self.active:
            self.counts["lat_unexpected"] += 1
            return
        lic = self.lic
        assert lic is not None  # only an active link takes frames
        vals = (f.z, f.p, f.sl, f.sr)
        lims = (
            (lic.c_counts_min, lic.c_counts_max),
            (lic.p_counts_min, lic.p_counts_max),
            (lic.s_counts_min, lic.s_counts_max),
            (lic.s_counts_min, lic.s_counts_max),
        )
        oks = self._checked(vals, FRAME_CHANNELS, lims, "lat_range_errors")
        self._lat.on_sample(f.counter, vals, oks, ref, wide, self.pending)

    def on_door_frame(self, f: DoorFrame, ref: int | None, wide: bool = False) -> None:
        """A door sample whose frame checked (DOOR_SAMPLE: CRC; DOOR_SAMPLES_FD_AUTH: CRC, MAC
        and freshness, ``wide``: a 16-bit counter); ``ref`` as for ``on_frame``."""
        if not self.doors:
            self.counts["door_unexpected"] += 1
            return
        lic = self.lic
        assert lic is not None
        vals = (f.left, f.right)
        lim = (lic.d_counts_min, lic.d_counts_max)
        oks = self._checked(vals, DOOR_FRAME_CHANNELS, (lim, lim), "door_range_errors")
        self._door.on_sample(f.counter, vals, oks, ref, wide, self.pending)

    def resolve_presync(self, head: int) -> None:
        """The central stream's first counter is known: place the frames that came before."""
        self._lat.resolve_presync(head)
        self._door.resolve_presync(head)

    def take_back_behind(self, head: int) -> None:
        """A sender restart at ``head``: its frames that came behind the old stream."""
        self._lat.take_back_behind(head)
        self._door.take_back_behind(head)

    def drop_behind(self) -> None:
        """The stream goes on in sequence: what came behind it was late (every central frame
        asks: the aligners' stores are looked at, not called)."""
        if self._lat._behind:
            self._lat._behind = {}
        if self._door._behind:
            self._door._behind = {}

    def has(self, counter: int) -> bool:
        """The lateral sample of central sample ``counter`` has arrived (its door sample too,
        when a door is coded)."""
        return self._lat.has(counter) and (not self.doors or self._door.has(counter))

    def take(self, counter: int) -> tuple:
        """The lateral sample for central sample ``counter``: (z, ok, p, ok, sl, ok, sr, ok,
        dl, ok, dr, ok); an uncoded channel as ``acu run`` feeds an absent one (0, present)."""
        vals, oks = self._lat.take(counter)
        chans = FRAME_CHANNELS
        if self.doors:
            dv, dok = self._door.take(counter)
            vals, oks, chans = vals + dv, oks + dok, chans + DOOR_FRAME_CHANNELS
        out: list = []
        for c, v, ok in zip(chans, vals, oks, strict=True):
            out += [v, ok] if self.fitted[c] else [0, True]
        if not self.doors:
            out += [0, True, 0, True]
        return tuple(out)

    # ---- the engine --------------------------------------------------------------------------
    def step(self, y: int, y_ok: bool, lat: tuple, k: int) -> list[str]:
        """Step the lateral engine on sample ``k`` (the frontal engine's index of the same
        sample); returns the outputs fired at it. :raises RuntimeError: the two engines'
        sample indices differ (a bug: the node counts it as an internal fault)."""
        eng = self.engine
        assert eng is not None
        if eng.k != k:
            raise RuntimeError(f"lateral engine at sample {eng.k}, the frontal one at {k}")
        if not self.fitted["y"]:
            y, y_ok = 0, True
        z, z_ok, p, p_ok, sl, sl_ok, sr, sr_ok, dl, dl_ok, dr, dr_ok = lat
        eng.step(y, y_ok, z, z_ok, sl, sl_ok, sr, sr_ok, p, p_ok, dl, dl_ok, dr, dr_ok)
        return [o for o in LATERAL_OUTPUTS if eng.outputs[o] == k]

    def fault_mask(self) -> int:
        """Bit i: the lateral channel CHANNELS[i] is coded and its front end faulted."""
        eng = self.engine
        if eng is None:
            return 0
        return sum(
            1 << i for i, c in enumerate(CHANNELS) if self.fitted[c] and eng.fe[c].fault is not None
        )

    def deploy_signals(self, fired: list[str], k: int) -> dict:
        """ACU_DEPLOY_LAT's signals for the outputs ``fired`` at sample ``k``."""
        eng = self.engine
        assert eng is not None and self.lic is not None
        names = ("ThoraxLeft", "CurtainLeft", "ThoraxRight", "CurtainRight", "RollPretensioners")
        sig = {
            n: int(eng.outputs[o] is not None) for n, o in zip(names, LATERAL_OUTPUTS, strict=True)
        }
        by = {eng.fired_by[o] for o in fired}
        roll_deg = eng.phi * self.lic.phi_unit_deg
        sig.update(
            RollDirection=ROLL_DIRECTIONS[eng.roll_direction],
            SidePath=int("side" in by),
            DoorPath=int("door" in by),
            RolloverPath=int("rollover" in by),
            DecisionSample=k & 0xFFFF,
            FiredNow=sum(1 << i for i, o in enumerate(LATERAL_OUTPUTS) if o in fired),
            RollAngle=max(-327.68, min(327.67, round(roll_deg, 2))),
        )
        return sig


__all__ = [
    "CODING_SIGNALS",
    "COUNTS",
    "DOOR_FRAME_CHANNELS",
    "FAULT_SIGNALS",
    "LAT_AHEAD",
    "LateralLink",
    "coding_from_vehicle",
    "coding_signals",
    "fault_signals",
    "lateral_active",
]
