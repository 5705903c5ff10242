"""Which of a paced board's streamed reports a control tick gets, so that no tick waits for one.

The board samples on its own clock and streams a report every period; the host's tick reads
once per period at some phase against it. Every read must return a sample newer than the one
before (the controllers refuse a time that does not increase) and no read may wait for the
board. `ReportBuffer` keeps the last few reports with their arrival times and decides:

- a new report is here: the newest; or, when two are new and the newest is younger than the
  caller usually finds one (a late tick), the one before it, so that the next, punctual tick
  finds one new too instead of none (the usual age is the median of the last 15 reads'; a
  newest report that is safely old every time moves it, so the caller does not stay behind);
- none is here (a report lost or corrupted, a latency that moved the board's instants past the
  tick's): an estimate, extrapolated from the last two reports to the read's instant on the
  board's clock, kept below the time of the report that may still come. It takes no report's
  place, so the caller is one report behind afterwards: the read phase is re-acquired in that
  single tick, whatever moved it. (Waiting for the next report instead is what used to make
  every later tick wait too.)

Pure bookkeeping, no I/O and no clock of its own: the caller passes `now` (docs/wire_protocol.md,
*Reads and timing*).
"""

from __future__ import annotations

import collections
import dataclasses
import statistics

from antiswing.drivers import protocol as wire

BEHIND_MARGIN_PERIODS = 0.05   # against the board's jitter in "younger than usual"
ESTIMATE_BELOW_PERIODS = 0.1   # an estimate stays this far below the next report's time
SAFE_AGE_PERIODS = 0.2         # a report this old is past any jitter of the board's instants
AGES_KEPT = 15


@dataclasses.dataclass(frozen=True, slots=True)
class Received:
    report: wire.Report
    arrived_at: float   # the caller's clock
    number: int         # 1, 2, ... on this link

    @property
    def tick(self) -> int:
        return self.report.tick


class ReportBuffer:
    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._recent: collections.deque[Received] = collections.deque(maxlen=3)
        self._returned_tick: int | None = None   # the last report returned
        self._returned_t: float | None = None    # the last sample returned (report or estimate)
        self._ages: collections.deque[float] = collections.deque(maxlen=AGES_KEPT)
        self.received = 0    # new reports
        self.stale = 0       # reports not newer than the newest (repeated, overtaken)
        self.behind = 0      # reads that returned the report before the newest
        self.estimated = 0   # reads that found no new report

    # --- arrivals ------------------------------------------------------------------------------
    def add(self, report: wire.Report, now: float) -> bool:
        """Keep a report that is newer than every one so far; False (counted) otherwise."""
        if self._recent and report.tick <= self._recent[-1].tick:
            self.stale += 1
            return False
        self.received += 1
        self._recent.append(Received(report, now, self.received))
        return True

    @property
    def newest(self) -> Received | None:
        return self._recent[-1] if self._recent else None

    def silent_for(self, now: float) -> float:
        """How long since the newest report arrived (infinite before the first)."""
        return now - self._recent[-1].arrived_at if self._recent else float("inf")

    def has_new(self) -> bool:
        return bool(self._candidates())

    # --- reads ---------------------------------------------------------------------------------
    def _candidates(self) -> list[Received]:
        floor_t = -1.0 if self._returned_t is None else self._returned_t
        floor_tick = -1 if self._returned_tick is None else self._returned_tick
        return [r for r in self._recent
                if r.tick > floor_tick and r.tick * self.period_s > floor_t]

    def take(self, now: float, paced: bool = True) -> Received | None:
        """The report this read returns, or None when no new one is here."""
        candidates = self._candidates()
        if not candidates:
            return None
        chosen = candidates[-1]
        age = now - chosen.arrived_at
        if len(candidates) == 1:
            self._ages.append(age)
        elif paced and self._ages:
            if age < statistics.median(self._ages) - BEHIND_MARGIN_PERIODS * self.period_s:
                chosen = candidates[-2]
                self.behind += 1
            if age >= SAFE_AGE_PERIODS * self.period_s:
                # a newest report that is always here in time (the board's instants moved
                # earlier) becomes the usual one after a few reads: no staying behind for good
                self._ages.append(age)
        self._returned_tick, self._returned_t = chosen.tick, chosen.tick * self.period_s
        return chosen

    def estimate(self, now: float) -> tuple[float, tuple[float, float, float, float]]:
        """For a read that found no new report: (board time, encoder counts x, gamma, phi,
        theta) extrapolated from the last two reports. Needs one report at least."""
        last = self._recent[-1]
        period = self.period_s
        t = last.tick * period + (now - last.arrived_at)
        if self._returned_t is not None:
            # below the report that may still come, so that it can be the next read's
            t = min(t, self._returned_t + (1.0 - ESTIMATE_BELOW_PERIODS) * period)
        counts = _counts(last.report)
        if len(self._recent) >= 2:
            before = self._recent[-2]
            span = (last.tick - before.tick) * period
            ahead = (t - last.tick * period) / span
            counts = tuple(c + (c - b) * ahead for c, b in zip(counts, _counts(before.report)))
        self._returned_t = t
        self.estimated += 1
        # the caller reads too early for the report it expects: that report's age at the next
        # read, about a period, is the caller's usual one from now on
        self._ages.clear()
        self._ages.append(min(now - last.arrived_at, period))
        return t, counts


def _counts(report: wire.Report) -> tuple[float, float, float, float]:
    return float(report.x), float(report.gamma), float(report.phi), float(report.theta)
