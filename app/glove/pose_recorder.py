"""Recording the calibration protocol live: raw samples from a Zenoh key, one labelled take per pose.

The dashboard's calibration wizard (app/dashboard/calibration.py) owns one. Every raw sample on the key
(app/glove/raw.py) is decoded in a Mailbox: a bad one is counted by its reason and logged at a limited
rate, never raised, and the mailbox's newest good sample is the live sign that the device sends. While a
take is open (`start(pose)` ... `stop()`), each good sample is also appended to it; the operator performs
the pose from rest and back to rest meanwhile, so the take holds what app/glove/calibration.py observes.
A pose has at most one take: recording it again replaces it (redo), `skip` drops it. `recording()` joins
the takes in the order they were recorded, every sample labelled with its pose: the RawRecording that
`fit_calibration` fits and `write_raw` writes for `handmap calibrate`. Its `t` keeps each take's own
sample times, moved so that every take starts TAKE_GAP_S after the previous one ended (a raw CSV's time
must increase, and a device's clock may restart between two takes; the fit does not read t).

Thread-safe: samples arrive on a Zenoh thread, start / stop / skip come from GUI callbacks.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.errors import GloveProfileError
from app.glove.calibration import POSES
from app.glove.profile import GloveProfile
from app.glove.raw import RawRecording, RawSample, raw_decoder
from app.transport.mailbox import Mailbox, MailboxStats

MIN_TAKE_SAMPLES = 5  # a take with fewer is refused (the device did not send, or Stop came too soon)
TAKE_GAP_S = 1.0  # the time between two takes in the joined recording [s]
MAX_TAKE_SAMPLES = 100_000  # samples kept per take (~16 min at 100 Hz); later ones are counted as overflow


@dataclass(frozen=True)
class RecorderStatus:
    """A consistent snapshot of the recorder."""

    recording: str | None  # the pose whose take is open (None: none)
    open_samples: int  # samples in the open take so far
    takes: dict[str, int]  # pose -> samples of its take, in the order recorded
    skipped: tuple[str, ...]  # poses left out on purpose, in POSES order
    raw: MailboxStats  # every sample on the key: received (good), rejected (by reason)
    last_sample_age_s: float | None  # since the newest good sample arrived [s] (None: none yet)
    out_of_order: int  # samples of a take whose t was not after the take's previous one (left out)
    overflow: int  # samples beyond MAX_TAKE_SAMPLES of a take (left out)


class PoseRecorder:
    """One labelled take per calibration pose, from the raw samples on `raw_key`."""

    def __init__(self, profile: GloveProfile, raw_key: str) -> None:
        self.profile, self.raw_key = profile, raw_key
        self._decode = raw_decoder(profile)
        self.mailbox: Mailbox[RawSample] = Mailbox(self._decode, name=raw_key)
        self._lock = threading.Lock()
        self._open: str | None = None
        self._t: list[float] = []
        self._values: list[np.ndarray] = []
        self._takes: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # pose -> t (T,) [s], values (T, n)
        self._skipped: set[str] = set()
        self._out_of_order = self._overflow = 0

    def subscribe(self, session: Any) -> Any:
        """Feed the recorder from raw_key on this session; returns the subscriber (undeclare it to stop)."""
        return self.mailbox.subscribe(session, self.raw_key, self._read)

    def _read(self, sample: Any) -> RawSample:
        """A Zenoh sample -> RawSample (DecodeError for a bad one, which the mailbox counts), kept if a take is open."""
        raw = self._decode(sample.payload.to_bytes())
        self.add(raw)
        return raw

    def add(self, sample: RawSample) -> None:
        """Append a decoded sample to the open take, if any (any thread)."""
        with self._lock:
            if self._open is None:
                return
            if self._t and sample.t <= self._t[-1]:
                self._out_of_order += 1
            elif len(self._t) >= MAX_TAKE_SAMPLES:
                self._overflow += 1
            else:
                self._t.append(sample.t)
                self._values.append(sample.values)

    def start(self, pose: str) -> None:
        """Open a take of `pose` (its old take, if any, is replaced when this one stops)."""
        if pose not in POSES:
            raise GloveProfileError(f"unknown pose {pose!r}; valid: {', '.join(POSES)}")
        with self._lock:
            if self._open is not None:
                raise GloveProfileError(f"{self._open} is being recorded: stop it first")
            self._open, self._t, self._values = pose, [], []

    def stop(self) -> tuple[str, int]:
        """Close the open take and keep it as its pose's; returns (pose, samples). Refused (the pose keeps its
        old take) with fewer than MIN_TAKE_SAMPLES samples."""
        with self._lock:
            pose, t, values = self._open, self._t, self._values
            if pose is None:
                raise GloveProfileError("no pose is being recorded: press Record first")
            self._open, self._t, self._values = None, [], []
            if len(t) < MIN_TAKE_SAMPLES:
                raise GloveProfileError(
                    f"{pose}: only {len(t)} samples arrived during the take (at least {MIN_TAKE_SAMPLES}); "
                    f"is the device bridge publishing on {self.raw_key}? Record it again"
                )
            self._takes.pop(pose, None)  # a redo goes to the end: the takes stay in recording order
            self._takes[pose] = (np.array(t), np.stack(values))
            self._skipped.discard(pose)
        return pose, len(t)

    def skip(self, pose: str) -> None:
        """Leave `pose` out: its take (if any) is dropped (an open take of it is closed)."""
        if pose not in POSES:
            raise GloveProfileError(f"unknown pose {pose!r}; valid: {', '.join(POSES)}")
        with self._lock:
            if self._open == pose:
                self._open, self._t, self._values = None, [], []
            self._takes.pop(pose, None)
            self._skipped.add(pose)

    def next_pose(self, after: str | None = None) -> str | None:
        """The first pose of POSES (after `after`, wrapping) neither recorded nor skipped; None when all are done."""
        with self._lock:
            done = set(self._takes) | self._skipped
        start = 0 if after is None else POSES.index(after) + 1
        order = POSES[start:] + POSES[:start]
        return next((p for p in order if p not in done), None)

    def recording(self) -> RawRecording:
        """The takes joined in recording order, labelled with their poses; GloveProfileError without any."""
        with self._lock:
            takes = list(self._takes.items())
        if not takes:
            raise GloveProfileError("no pose recorded yet: record at least rest and the poses of every joint")
        labels = [pose for pose, (t, _) in takes for _ in range(len(t))]
        times, end = [], -np.inf
        for _, (t, _) in takes:  # each take's own times, moved to start TAKE_GAP_S after the previous one ended
            start = t[0] if end == -np.inf else end + TAKE_GAP_S
            times.append(t - t[0] + start)
            end = times[-1][-1]
        t = np.concatenate(times)
        values = np.concatenate([v for _, (_, v) in takes])
        return RawRecording(t, self.profile.used, values, labels)

    def status(self) -> RecorderStatus:
        """A snapshot (any thread)."""
        latest = self.mailbox.latest
        with self._lock:
            return RecorderStatus(
                recording=self._open,
                open_samples=len(self._t),
                takes={pose: len(t) for pose, (t, _) in self._takes.items()},
                skipped=tuple(p for p in POSES if p in self._skipped),
                raw=self.mailbox.stats(),
                last_sample_age_s=None if latest is None else max(0.0, time.time() - latest.t_received),
                out_of_order=self._out_of_order,
                overflow=self._overflow,
            )
