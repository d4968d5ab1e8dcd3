"""Sensor voting: which IMU instance the estimator flies on, as PX4's sensor voter chooses
(its DataValidator and DataValidatorGroup: per-instance error counts, timeouts, a stale
check, priority to the instance in use), with the cross-check a third instance allows.

One `Voter` per quantity (gyro, accelerometer: PX4 votes them apart). Every tick each
instance's sample (or its absence) is checked:

- **timeout**: no sample this tick; TIMEOUT_TICKS in a row and the instance is rejected;
- **implausible**: not finite, outside the sensor's range, or a jump from its own last
  reading that no airframe makes in one tick and no other instance in use shares (a
  touchdown that snaps the rates to zero is every instance's);
- **stale**: the very same reading STALE_SAMPLES times in a row, from an instance that was
  seen noisy at rest (a noiseless simulator's IMU repeats itself on the ground: it is not
  judged by this); rejected at once;
- **inconsistent** (three or more instances in use): its reading, low-passed, away from the
  others' median by more than the threshold; the median needs a majority, so two
  instances that disagree are reported, not judged.

Each failed check adds one to the instance's error density, each clean sample takes one
off; at REJECT_DENSITY the instance is rejected (PX4's error density), and it is healthy
again after RECOVER_TICKS clean samples, kept as a spare: the instance in use changes only
when it fails.

Offsets: at rest, before the estimator aligns, each instance's offset from instance 0's
reading is learnt (the vehicle is still, so the difference is the bias difference); an
instance's reading less its offset is what instance 0 would have read, so a switch hands
the estimator a stream its bias estimate already fits: no transient for the controller.

A sample that fails this tick's checks is not given to the estimator: the next instance
that passes is, or, with none, the last good sample is held (at most TIMEOUT_TICKS).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ftc_core.model import ACCEL_RANGE_M_S2

TIMEOUT_TICKS = 5  # 20 ms at 250 Hz, PX4 DataValidator's default timeout
# the same reading this many times: stuck. PX4's DataValidator waits for 100 (real sensors'
# quantised readings repeat at rest); a sensor seen noisy at rest (NOISY_RUN changing
# samples in a row: one sent faster than it samples never is) repeats all three axes 12
# times (48 ms) only when stuck, and a stuck gyro flown on for 0.1 s tilts a hovering
# vehicle by 18 deg (seen)
STALE_SAMPLES = 12
REJECT_DENSITY = 20  # errors net of clean samples (PX4 flags at its error-density window)
RECOVER_TICKS = 500  # 2 s of clean samples: a rejected instance is a spare again
NOISY_RUN = 50  # changing samples in a row at rest: the instance is a noisy (real) sensor
LPF_ALPHA = 0.08  # the inconsistency filter: tau about 50 ms at 250 Hz
OFFSET_ALPHA = 0.02  # the offsets' filter at rest: tau about 0.2 s


def _finite(v: np.ndarray) -> bool:
    """np.all(np.isfinite(v)) of a 3-vector, without numpy's per-call cost (every tick)."""
    a, b, c = v.tolist()
    return math.isfinite(a) and math.isfinite(b) and math.isfinite(c)


def _absmax(v: np.ndarray) -> float:
    """float(np.max(np.abs(v))) of a 3-vector (the voter's only kind), in floats; a NaN
    anywhere gives NaN, as numpy's max does (Python's max would depend on where it is)."""
    a, b, c = v.tolist()
    return max(abs(a), abs(b), abs(c)) if a == a and b == b and c == c else math.nan


@dataclass(frozen=True, slots=True)
class VoterConfig:
    name: str  # "gyro" / "accel", as the messages say it
    range: float  # |reading| above this on an axis: outside the sensor's range
    jump: float  # change from the last taken value on an axis, per tick: implausible
    inconsistent: float  # low-passed distance from the median on an axis: inconsistent
    instant: float  # distance from the median this tick: not taken this tick


# PX4 SITL's IMU: +-2000 deg/s, +-16 g. A quadrotor's angular acceleration stays well under
# 500 rad/s^2 (2 rad/s in a 4 ms tick) and its acceleration's change under 30 m/s^2 per
# tick, touchdowns included; a gyro WRONG (0.05 rad/s) and an accelerometer WRONG (0.5
# m/s^2) are 50 and 60 sigma of the filtered noise from the median.
GYRO = VoterConfig("gyro", math.radians(2000.0) * 0.999, 2.0, 0.02, 0.5)
ACCEL = VoterConfig("accel", ACCEL_RANGE_M_S2 * 0.999, 30.0, 0.25, 5.0)


@dataclass(slots=True)
class Instance:
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    last_raw: np.ndarray | None = None
    last_corr: np.ndarray | None = None  # the last reading less its offset
    density: int = 0
    missing: int = 0
    equal: int = 0
    changing: int = 0  # changing samples in a row (at rest, for `noisy`)
    noisy: bool = False
    clean: int = 0  # clean samples in a row
    diff: np.ndarray = field(default_factory=lambda: np.zeros(3))  # low-passed, to the median
    rejected: str = ""  # why, when rejected
    said_disagree: bool = False
    trusted_tick: int = -1  # the last tick its reading was clean and changing
    bad_run: int = 0  # failed checks in a row
    flagged: np.ndarray | None = None  # this tick's reading, failed, clipped to the range


class Voter:
    """The vote for one quantity over the instances seen (ids 0..)."""

    def __init__(self, cfg: VoterConfig) -> None:
        self.cfg = cfg
        self.inst: dict[int, Instance] = {}
        self.selected: int | None = None
        self.last_good: np.ndarray | None = None
        self.held = 0  # ticks the last good sample has been held
        self.lost = False  # no instance left: the estimator has nothing to fly on
        self.switches = 0
        self.events: list[tuple[bool, str]] = []  # (bad, text) to say, drained by the caller
        self.enabled = True  # False: instance 0 taken as it comes (for tests that show the need)
        self.n = 0  # ticks voted

    # -- the tick ---------------------------------------------------------------------------------
    def vote(self, samples: dict[int, np.ndarray | None], at_rest: bool) -> np.ndarray | None:
        """This tick's samples (id -> raw reading, None: not updated this tick); the reading
        to give the estimator, None when there is none (held too long, or every instance
        rejected: `lost`)."""
        self.n += 1
        if not self.enabled:
            v = samples.get(0)
            return v if v is not None and bool(np.all(np.isfinite(v))) else None
        for k in samples:
            self.inst.setdefault(k, Instance())
        if at_rest:
            self._learn_offsets(samples)
        passed = self._check(samples)
        self._judge()
        out = self._choose(passed)
        if out is not None:
            self.last_good, self.held = out, 0
            return out
        if self.last_good is not None and self.held < TIMEOUT_TICKS and not self.lost:
            self.held += 1
            return self.last_good
        return None

    def _learn_offsets(self, samples: dict[int, np.ndarray | None]) -> None:
        ref = samples.get(0)
        for k, v in samples.items():
            st = self.inst[k]
            if v is None or not _finite(v):
                continue
            if st.last_raw is not None:
                st.changing = st.changing + 1 if v.tolist() != st.last_raw.tolist() else 0
                st.noisy = st.noisy or st.changing >= NOISY_RUN
            if k and ref is not None and _finite(ref):
                st.offset += OFFSET_ALPHA * ((v - ref) - st.offset)

    def _check(self, samples: dict[int, np.ndarray | None]) -> dict[int, np.ndarray]:
        """Each instance's checks on this tick; the corrected readings that passed."""
        c = self.cfg
        corrected = {k: v - self.inst[k].offset for k, v in samples.items()
                     if v is not None and _finite(v)}
        usable = [k for k in corrected if not self.inst[k].rejected]
        med = np.median([corrected[k] for k in usable], axis=0) if len(usable) >= 3 else None
        # each instance's change since its own last reading; a change every other instance
        # in use shares is the vehicle's (a touchdown snaps the rates), not a fault
        steps = {k: corrected[k] - self.inst[k].last_corr for k in corrected
                 if self.inst[k].last_corr is not None}
        passed = {}
        for k, st in self.inst.items():
            v = samples.get(k)
            if v is None:
                st.missing += 1
                st.clean = 0
                if st.missing >= TIMEOUT_TICKS and not st.rejected:
                    self._reject(k, "timeout")
                continue
            st.missing = 0
            bad = k not in corrected or _absmax(v) > c.range
            if not bad and st.last_raw is not None and v.tolist() == st.last_raw.tolist():
                st.equal += 1
                bad = st.noisy and st.equal >= STALE_SAMPLES  # (rejected in _judge)
            else:
                st.equal = 0
            st.last_raw = v
            if k in corrected:
                st.last_corr = corrected[k]
            if not bad and k in steps and _absmax(steps[k]) > c.jump:
                bad = not any(_absmax(steps[j] - steps[k]) < 0.5 * c.jump
                              for j in steps if j != k and not self.inst[j].rejected)
            if not bad and med is not None:
                st.diff += LPF_ALPHA * ((corrected[k] - med) - st.diff)
                bad = (_absmax(st.diff) > c.inconsistent
                       or _absmax(corrected[k] - med) > c.instant)
            if bad:
                st.density += 1
                st.clean = 0
                st.bad_run += 1
                st.flagged = None if k not in corrected else np.clip(corrected[k], -c.range,
                                                                     c.range)
            else:
                st.bad_run = 0
                st.density = max(0, st.density - 1)
                st.clean += 1
                passed[k] = corrected[k]
                if not st.equal and st.clean >= 3:  # (garbage passes a check now and then)
                    st.trusted_tick = self.n - 2
        return passed

    def _judge(self) -> None:
        for k, st in self.inst.items():
            if not st.rejected and st.noisy and st.equal >= STALE_SAMPLES:
                self._reject(k, "stuck")
            elif not st.rejected and st.density >= REJECT_DENSITY:
                why = "stuck" if st.equal >= STALE_SAMPLES else (
                    "inconsistent" if _absmax(st.diff) > self.cfg.inconsistent
                    else "implausible")
                self._reject(k, why)
            elif st.rejected and st.clean >= RECOVER_TICKS:
                st.rejected, st.density = "", 0
                self.events.append((False, f"IMU: {self.cfg.name} {k + 1} healthy again"))
                if self.lost:
                    self.lost = False
        self._disagree()

    def _disagree(self) -> None:
        """Two instances left that disagree: said once, not judged (no majority)."""
        usable = [k for k, st in self.inst.items() if not st.rejected]
        if len(usable) != 2 or self.last_raw_missing(usable):
            return
        a, b = (self.inst[k] for k in usable)
        va, vb = a.last_raw - a.offset, b.last_raw - b.offset  # type: ignore[operator]
        far = _absmax(va - vb) > 2.0 * self.cfg.inconsistent
        if far and not a.said_disagree:
            a.said_disagree = True
            self.events.append((True, f"IMU: {self.cfg.name} {usable[0] + 1} and "
                                      f"{usable[1] + 1} disagree"))
        elif not far:
            a.said_disagree = False

    def last_raw_missing(self, ks: list[int]) -> bool:
        return any(self.inst[k].last_raw is None for k in ks)

    def _reject(self, k: int, why: str) -> None:
        st = self.inst[k]
        st.rejected = why
        healthy = [j for j, s in self.inst.items() if not s.rejected]
        if self.selected == k or self.selected is None:
            self.selected = healthy[0] if healthy else None
            if self.selected is not None:
                self.switches += 1
        text = f"IMU: {self.cfg.name} {k + 1} rejected ({why})"
        if self.selected is not None and self.selected != k:
            text += f", using {self.selected + 1}"  # (a STATUSTEXT holds 50 characters)
        self.events.append((True, text))
        if not healthy and not self.lost:
            self.lost = True
            self.events.append((True, f"IMU: no healthy {self.cfg.name} left"))

    def _choose(self, passed: dict[int, np.ndarray]) -> np.ndarray | None:
        if self.selected is None and not self.lost:
            healthy = sorted(k for k, st in self.inst.items() if not st.rejected)
            self.selected = healthy[0] if healthy else None
        if self.lost:
            return None
        # with two or more instances in use, a reading is handed on only when another one
        # agrees with it: every instance failing at once (garbage on all) leaves none to
        # hand on, where the one nearest their median would otherwise pass its checks
        in_use = [k for k, st in self.inst.items() if not st.rejected and st.last_corr is not None
                  and st.missing == 0]
        order = [self.selected] + sorted(k for k in passed if k != self.selected)
        for k in order:  # the instance in use first; another this tick only
            if k not in passed or self.inst[k].rejected:
                continue
            if len(in_use) < 2 or self._agrees(passed[k], k, in_use):
                return passed[k]
        # the first failed reading of a run is handed on, clipped to the range, when no other
        # disagrees with it: a touchdown's spike is the vehicle's (seen: an estimate that
        # missed it took 5 s to see the vehicle had stopped); a second in a row is held
        st = self.inst.get(self.selected)  # type: ignore[arg-type]
        if (st is not None and st.bad_run == 1 and st.flagged is not None
                and (len(in_use) < 2 or self._agrees(st.flagged, self.selected, in_use))):
            return st.flagged
        return None

    def _agrees(self, v: np.ndarray, k: int | None, in_use: list[int]) -> bool:
        return any(_absmax(v - self.inst[j].last_corr) < self.cfg.instant  # type: ignore[operator]
                   for j in in_use if j != k)

    # -- what it says ---------------------------------------------------------------------------
    @property
    def suspect(self) -> bool:
        """A reading in doubt: held, lost, or an instance in use with errors counted."""
        return self.enabled and (self.held > 0 or self.lost or any(
            st.density > 0 and not st.rejected for st in self.inst.values()))

    def trusted_tick(self) -> int:
        """The last tick any instance's reading was clean and changing (a stuck one's
        repeats are not): where the readings stopped being believable."""
        return max((st.trusted_tick for st in self.inst.values()), default=-1)

    def rejected(self) -> list[int]:
        return sorted(k for k, st in self.inst.items() if st.rejected)

    def drain(self) -> list[tuple[bool, str]]:
        out, self.events = self.events, []
        return out


# -- GPS ----------------------------------------------------------------------------------------
GPS_STEP_MIN_M = 0.3  # a rejected fix this far from the last fix's innovation: a step
GPS_STEP_SIGMAS = 10.0  # ... or this many of the receiver's sigmas, whichever is more
GPS_STEP_WINDOW_S = 0.35  # fixes further apart than this are not compared
GPS_SWITCH_REJECTS = 3  # the receiver in use rejected this many fixes in a row: switch
GPS_TRUST_AGAIN = 3  # a stepped receiver passing this many fixes in a row is trusted again
GPS_SILENT_S = 0.5  # the receiver in use silent this long while another speaks: switch


@dataclass(slots=True)
class Receiver:
    prev: np.ndarray | None = None  # the last fix's position innovation
    prev_t: float = -math.inf
    arrived_s: float = -math.inf
    rejects: int = 0  # rejected fixes in a row
    passes: int = 0  # accepted (or passing) fixes in a row
    stepped: bool = False  # jumped away from the estimate: not followed, not reset onto


class GpsVoter:
    """Which GPS receiver the estimator fuses, and whether a receiver is to be believed.

    The receiver in use is fused; a spare is only tested against the estimate (EKF2's test
    ratio, nothing fused). A receiver is **stepped** when a fix it sends is rejected and its
    innovation jumped from the previous fix's by more than GPS_STEP_MIN_M (or
    GPS_STEP_SIGMAS of its noise) within GPS_STEP_WINDOW_S: a healthy IMU cannot carry the
    estimate that far between two fixes, so the receiver moved, not the vehicle (an offset,
    a spoofer, garbage). A stepped receiver's position is neither fused nor reset onto
    (Estimator._unlock); its velocity, gated on its own as EKF2 gates it, still is. With two
    the other is used, with one the vehicle dead-reckons its position and the position
    failsafe lands it, as for a lost GPS. It is trusted again after GPS_TRUST_AGAIN fixes that pass the gate.
    What stays undetectable: an offset that grows slower than the estimate's own drift
    (a slow ramp within the filter's noise) is followed, as by EKF2."""

    def __init__(self) -> None:
        self.rx: dict[int, Receiver] = {}
        self.selected = 0
        self.switches = 0
        self.events: list[tuple[bool, str]] = []
        self.enabled = True

    def arrive(self, k: int, t_s: float) -> None:
        self.rx.setdefault(k, Receiver()).arrived_s = t_s
        cur = self.rx.get(self.selected)
        if self.enabled and k != self.selected and (cur is None or t_s - cur.arrived_s > GPS_SILENT_S):
            self._switch(k, "silent")

    def observe(self, k: int, innovation: np.ndarray, accepted: bool, sigma_m: float,
                t_s: float) -> None:
        """A fix of receiver k tested (and, if in use, fused) at its time t_s."""
        r = self.rx.setdefault(k, Receiver())
        step = max(GPS_STEP_MIN_M, GPS_STEP_SIGMAS * sigma_m)
        if (self.enabled and not accepted and r.prev is not None and t_s - r.prev_t < GPS_STEP_WINDOW_S
                and float(np.max(np.abs(innovation - r.prev))) > step and not r.stepped):
            r.stepped = True
            self.events.append((True, f"GPS {k + 1}: jumped {float(np.linalg.norm(innovation)):.1f}"
                                      " m, not followed"))
        r.prev, r.prev_t = innovation.copy(), t_s
        if accepted:
            r.rejects, r.passes = 0, r.passes + 1
            if r.stepped and r.passes >= GPS_TRUST_AGAIN:
                r.stepped = False
                self.events.append((False, f"GPS {k + 1}: consistent again"))
        else:
            r.rejects, r.passes = r.rejects + 1, 0
        if self.enabled and k == self.selected and (r.stepped or r.rejects >= GPS_SWITCH_REJECTS):
            spare = [j for j, o in sorted(self.rx.items()) if j != k and not o.stepped
                     and o.passes >= GPS_SWITCH_REJECTS and t_s - o.prev_t < GPS_STEP_WINDOW_S]
            if spare:
                self._switch(spare[0], "stepped" if r.stepped else "rejected")

    def trusted(self, k: int) -> bool:
        r = self.rx.get(k)
        return r is None or not r.stepped

    def _switch(self, k: int, why: str) -> None:
        old, self.selected = self.selected, k
        self.switches += 1
        self.events.append((True, f"GPS {old + 1} {why}, using GPS {k + 1}"))

    def drain(self) -> list[tuple[bool, str]]:
        out, self.events = self.events, []
        return out
