"""Which report a tick gets, on made-up arrival and read instants (no clock, no pty): a report
lost, late or early, a latency that moves, late ticks. Every read must return something newer
than the read before, and the read phase must be back within a tick of any disturbance."""

import pytest

from antiswing.drivers import protocol as wire
from antiswing.drivers.report_buffer import ReportBuffer

P = 0.01


def report(tick, x=0):
    return wire.Report(tick, x, 0, 0, 0, 0, 0, wire.STATUS_ENABLED, 0)


def run(reads, arrivals, x=lambda tick: 10 * tick):
    """Feed reports arriving at `arrivals` {tick: time} and read at `reads` (times); returns
    per read (board time returned, tick or None for an estimate, x in counts)."""
    buffer = ReportBuffer(P)
    events = sorted([(at, 0, tick) for tick, at in arrivals.items()]
                    + [(at, 1, None) for at in reads])
    out = []
    for at, kind, tick in events:
        if kind == 0:
            buffer.add(report(tick, x(tick)), at)
        elif (got := buffer.take(at)) is not None:
            out.append((got.tick * P, got.tick, got.report.x))
        else:
            t, counts = buffer.estimate(at)
            out.append((t, None, counts[0]))
    return out, buffer


def grid(first, last, phase, skip=()):
    return {k: k * P + phase for k in range(first, last) if k not in skip}


def reads_at(phase, n, late=None):
    late = late or {}
    return [k * P + phase + late.get(k, 0.0) for k in range(1, n)]


def assert_increasing(out):
    times = [t for t, _, _ in out]
    assert all(b > a for a, b in zip(times, times[1:]))


def test_steady_reads_take_each_report_once():
    out, buffer = run(reads_at(0.005, 50), grid(0, 60, 0.0))
    assert [tick for _, tick, _ in out] == list(range(1, 50))
    assert buffer.estimated == buffer.behind == 0


def test_one_lost_report_costs_one_estimate_and_the_next_read_is_punctual_again():
    out, buffer = run(reads_at(0.005, 60), grid(0, 70, 0.0, skip={20}))
    ticks = [tick for _, tick, _ in out]
    # the read of tick 20 estimates; from the next read on each takes its own report again
    assert ticks == list(range(1, 20)) + [None] + list(range(21, 60))
    assert buffer.estimated == 1
    t, _, x = out[19]
    assert 0.19 < t < 0.20 and x == pytest.approx(10 * t / P)   # extrapolated on the ramp
    assert_increasing(out)


def test_reports_that_come_later_than_the_reads_shift_the_phase_in_one_estimate():
    # from tick 20 the board's reports arrive 6 ms later: after the tick that reads them
    arrivals = {k: k * P + (0.006 if k >= 20 else 0.0) for k in range(0, 70)}
    out, buffer = run(reads_at(0.005, 60), arrivals)
    assert buffer.estimated == 1
    ticks = [tick for _, tick, _ in out]
    assert ticks[:19] == list(range(1, 20)) and ticks[19] is None
    assert ticks[20:] == list(range(20, 59))   # one report behind from then on, no gaps
    assert_increasing(out)


def test_reads_at_the_instant_of_the_reports_settle_behind_them_without_estimating_each_time():
    # arrivals jitter by ±0.3 ms around the reads' instant: half of them come after the read
    jitter = [0.0003, -0.0003, 0.0002, -0.0001, 0.0003, -0.0002]
    arrivals = {k: k * P + 0.005 + jitter[k % len(jitter)] for k in range(0, 210)}
    out, buffer = run(reads_at(0.005, 200), arrivals)
    assert buffer.estimated <= 2
    assert_increasing(out)
    ticks = [tick for _, tick, _ in out[10:]]
    assert None not in ticks and all(b - a == 1 for a, b in zip(ticks, ticks[1:]))


def test_a_late_tick_takes_the_older_report_and_the_next_tick_finds_its_own():
    out, buffer = run(reads_at(0.005, 40, late={20: 0.007}), grid(0, 50, 0.0))
    ticks = [tick for _, tick, _ in out]
    assert ticks == list(range(1, 40)) and buffer.behind == 1 and buffer.estimated == 0


def test_a_phase_that_moves_earlier_is_followed_within_a_few_reads():
    # reports shift 6 ms later at tick 20 (one estimate), then back to on time at tick 60
    arrivals = {k: k * P + (0.006 if 20 <= k < 60 else 0.0) for k in range(0, 130)}
    out, buffer = run(reads_at(0.005, 120), arrivals)
    assert_increasing(out)
    # back to the fresh report (one period less delay) within 15 reads, skipping one report
    assert [tick for _, tick, _ in out[-40:]] == list(range(80, 120))
    assert buffer.estimated == 1


def test_repeated_and_overtaken_reports_are_refused_and_counted():
    buffer = ReportBuffer(P)
    assert buffer.add(report(5), 0.0) and not buffer.add(report(5), 0.001)
    assert not buffer.add(report(4), 0.002) and buffer.stale == 2 and buffer.received == 1


def test_an_estimate_needs_no_second_report_and_holds_the_last_one():
    buffer = ReportBuffer(P)
    buffer.add(report(3, x=7), 0.0)
    assert buffer.take(0.001).tick == 3 and buffer.take(0.011) is None
    t, counts = buffer.estimate(0.011)
    assert 0.03 < t < 0.04 and counts[0] == 7.0
