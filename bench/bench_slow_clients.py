"""Slow consumers: WebSocket clients that never read must cost the others nothing.

`antiswing daemon` on the simulated crane (its own process, real uvicorn on 127.0.0.1, drives
enabled, holding) serves 40 lean full-rate clients in two phases of the same run:

1. baseline: the 40 clients alone;
2. the 40 clients plus 10 that complete the handshake and then never read (4 KiB receive
   buffers).

Each phase prints the normal clients' received rates (target: 100 Hz, as in the baseline), the
daemon's tick lateness (ratio of p99 to the baseline phase; target about 1), its RSS sampled
every second (target: bounded, a slow client's backlog is its bounded frame queue) and what the
daemon says about the slow clients (frames dropped, oldest first; frames queued). At the end
the slow clients read again: each should be told how many frames it lost, then get the newest
frames without a gap (or, after ~40 s of stall, uvicorn's keep-alive close, code 1011).
`--rounds N` alternates the two phases N times (the machine's other load falls on both).

    .venv/bin/python bench/bench_slow_clients.py [--seconds 60] [--clients 40] [--slow 10]
                                                 [--rounds 1]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import daemon_probe as probe

WARM_UP_S = 1.5   # for every client to connect before a phase is measured
DRAIN_S = 1.0     # the slow clients read again at the end, for this long


def phase(daemon: probe.DaemonProcess, seconds: float, clients: int, slow: int,
          queue: int | None = None) -> dict:
    """`clients` full-rate clients and `slow` that never read (frame queue `queue`, or the
    daemon's default), for `seconds`."""
    stalled = probe.stall(daemon.ws_url + (f"?queue={queue}" if queue else ""), slow)
    start = time.time() + WARM_UP_S
    end = start + seconds
    children = probe.spawn_clients(daemon.ws_url, clients, start, end)
    time.sleep(max(0.0, start - time.time()))
    daemon.post("/api/loop/reset-stats")
    cpu0, t0 = probe.cpu_seconds(daemon.pid), time.monotonic()
    rss = []
    while time.time() < end - 0.5:   # the last status while every client is still connected
        rss.append(probe.rss_bytes(daemon.pid))
        status = daemon.status()
        time.sleep(min(1.0, max(0.0, end - 0.5 - time.time())))
    rss.append(probe.rss_bytes(daemon.pid))
    cpu = (probe.cpu_seconds(daemon.pid) - cpu0) / (time.monotonic() - t0)
    received = probe.collect(children)
    resumed = [resumed_stream(seqs) for seqs in probe.drain(stalled, DRAIN_S)]
    for sock in stalled:
        sock.close()
    # The daemon's view of each client: the slow ones are those it could send little to.
    per_client = sorted(status["telemetry"]["per_client"], key=lambda c: c["sent"])
    return {"seconds": seconds, "loop": status["loop"], "rss": rss, "cpu": cpu,
            "rates": [n / seconds for n in received["counts"]],
            "closed_by_daemon": received["closed_by_daemon"],
            "slow": per_client[:slow], "subscribed": status["telemetry"]["clients"],
            "resumed": resumed}


def resumed_stream(seqs: list) -> dict:
    """What a slow client got once it read again: the daemon's last drop notice, the frames
    missing from its stream, and whether the frames after the notice run without a gap (the
    oldest were dropped, so what follows the notice is the newest, up to the live stream)."""
    notices = [i for i, s in enumerate(seqs) if isinstance(s, tuple) and s[0] == "dropped"]
    numbers = [s for s in seqs if not isinstance(s, tuple)]
    after = [s for s in seqs[notices[-1] + 1:] if not isinstance(s, tuple)] if notices else []
    closed = [s[1] for s in seqs if isinstance(s, tuple) and s[0] == "closed"]
    return {"told": seqs[notices[-1]][1] if notices else 0,
            "close_code": closed[0] if closed else None,
            "missing": sum(b - a - 1 for a, b in zip(numbers, numbers[1:])),
            "after_notice": len(after),
            "contiguous_after_notice": all(b == a + 1 for a, b in zip(after, after[1:]))}


def run(seconds: float, clients: int, slow: int, queue: int | None = None,
        rounds: int = 1) -> dict:
    """`rounds` pairs of phases on one daemon: the baseline (no slow clients), then with `slow`
    of them. Alternating them spreads the machine's other load over both."""
    with tempfile.TemporaryDirectory() as tmp, probe.DaemonProcess(tmp) as daemon:
        daemon.post("/api/driver/enable")
        pairs = [{"baseline": phase(daemon, seconds, clients, 0),
                  "slow": phase(daemon, seconds, clients, slow, queue)} for _ in range(rounds)]
        log = daemon.log_path.read_text()
    return {"rounds": pairs, "log": log}


def _mib(values) -> str:
    return ", ".join(f"{v / 2**20:.1f}" for v in values)


def describe(name: str, p: dict) -> None:
    late, loop = p["loop"]["lateness_ms"], p["loop"]
    rates, rss = p["rates"], p["rss"]
    every = max(1, len(rss) // 6)
    print(f"{name}: {len(rates)} normal clients received {min(rates):.1f}-{max(rates):.1f} "
          f"frames/s (closed by the daemon: {p['closed_by_daemon']}); clients subscribed "
          f"{p['subscribed']}; daemon CPU {p['cpu'] * 100:.1f} % of one core")
    print(f"  tick lateness p99 {late['p99']:.3f} ms, mean {late['mean']:.3f} ms, max "
          f"{late['max']:.2f} ms over {late['count']} ticks; late ticks {loop['late_ticks']}, "
          f"overruns {loop['overruns']}")
    print(f"  daemon RSS (MiB) every {every} s: {_mib(rss[::every])}; first {rss[0] / 2**20:.1f}, "
          f"last {rss[-1] / 2**20:.1f}, largest {max(rss) / 2**20:.1f}")
    if p["slow"]:
        dropped = [c["dropped"] for c in p["slow"]]
        print(f"  {len(p['slow'])} slow clients, still subscribed at the end: "
              f"{p['subscribed'] - len(rates)}; sent {min(c['sent'] for c in p['slow'])}-"
              f"{max(c['sent'] for c in p['slow'])} frames each, dropped (oldest first) "
              f"{min(dropped)}-{max(dropped)}, queued {max(c['queued'] for c in p['slow'])} at most")
        told = [r for r in p["resumed"] if r["told"] > 0 and r["told"] == r["missing"]
                and r["contiguous_after_notice"]]
        print(f"  reading again, {len(told)}/{len(p['resumed'])} were told exactly how many "
              f"frames they lost and then got the newest without a gap "
              f"({min(r['after_notice'] for r in p['resumed'])}+ frames after the notice); "
              f"closed by the daemon's side (keep-alive ping unanswered): "
              f"{sum(r['close_code'] is not None for r in p['resumed'])}, codes "
              f"{sorted({r['close_code'] for r in p['resumed'] if r['close_code']})}")


def report(r: dict) -> None:
    ratios = []
    for k, pair in enumerate(r["rounds"], 1):
        base, slow = pair["baseline"], pair["slow"]
        describe(f"round {k}, baseline, no slow clients", base)
        describe(f"round {k}, with {len(slow['slow'])} clients that never read", slow)
        b99, s99 = base["loop"]["lateness_ms"]["p99"], slow["loop"]["lateness_ms"]["p99"]
        ratios.append(s99 / b99)
        print(f"  ratio of tick lateness p99 to the baseline phase: {s99 / b99:.2f}; of the "
              f"slowest normal client's rate: {min(slow['rates']) / min(base['rates']):.3f}; "
              f"RSS growth over the slow phase "
              f"{(slow['rss'][-1] - slow['rss'][0]) / 2**20:+.1f} MiB")
    print(f"median ratio of p99 lateness, slow phase to baseline, over {len(ratios)} rounds: "
          f"{statistics.median(ratios):.2f} (target about 1)")
    print(f"daemon log: {len(r['log'].splitlines())} lines, "
          f"{r['log'].count('Traceback')} tracebacks")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="each phase (default 60)")
    parser.add_argument("--clients", type=int, default=40, help="normal full-rate clients")
    parser.add_argument("--slow", type=int, default=10, help="clients that never read")
    parser.add_argument("--queue", type=int, help="the slow clients' ?queue= (default: the "
                        "daemon's)")
    parser.add_argument("--rounds", type=int, default=1, help="pairs of phases, alternated")
    args = parser.parse_args()
    print(f"machine: {probe.machine()}", flush=True)
    report(run(args.seconds, args.clients, args.slow, args.queue, args.rounds))


if __name__ == "__main__":
    main()
