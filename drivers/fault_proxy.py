"""A fault-injecting serial proxy: a pseudo-terminal between a host and a board that loses,
repeats, delays and corrupts the frames passing through it (for tests and benchmarks).

`FaultProxy(board_device)` opens the board's device as a host would and offers a pty of its own
(`proxy.device`) for the host to open instead. A thread forwards the bytes both ways, cut into
frames (a sync byte to the end its length field gives: docs/wire_protocol.md), and applies each
direction's `Faults` to every frame: `drop`, `duplicate` and `corrupt` (one byte replaced)
are probabilities per frame, `drop_next` loses the next N frames, `flip_rate` is the probability
that any byte is replaced by another, `delay_s` a latency added to every
frame (order kept), `silent` drops everything (a frozen board, a cut cable). Faults can be changed
while frames flow; `FaultStats` count what was done to them. A seed makes a run repeatable.
With `link=PATH` the host opens a symlink to the proxy's pty, and `hang_up()` unplugs and replugs
it: the host's end hangs up and a new pty takes the link's path, as a USB adapter that drops off
the bus comes back under the same /dev/serial/by-id name.
"""

from __future__ import annotations

import contextlib
import dataclasses
import heapq
import os
import random
import selectors
import threading
import time
import tty

from antiswing.drivers import protocol as wire
from antiswing.errors import DriverError
from antiswing.realtime import request_fifo

REALTIME_PRIORITY = 12   # above the board emulator (11) and the daemon's control thread (10)


@dataclasses.dataclass
class Faults:
    """What happens to the frames of one direction (change the fields at any time)."""

    drop: float = 0.0         # probability a frame is lost
    drop_next: int = 0        # the next this many frames are lost (then it counts down to 0)
    duplicate: float = 0.0    # probability a frame is sent twice
    corrupt: float = 0.0      # probability a frame has one of its bytes replaced
    flip_rate: float = 0.0    # probability each byte is replaced by a different one
    delay_s: float = 0.0      # latency added to every frame
    silent: bool = False      # nothing gets through


@dataclasses.dataclass
class FaultStats:
    frames: int = 0           # frames (and stretches of garbage) that came in
    dropped: int = 0          # lost, including everything while silent
    duplicated: int = 0
    corrupted: int = 0        # frames with at least one byte replaced
    bytes_flipped: int = 0


def frame_end(buf: bytes | bytearray) -> int | None:
    """Where the frame that starts buf[0] ends: its length field counts the unescaped bytes.
    A chunk not starting with a sync byte ends at the next one; None while incomplete."""
    next_sync = buf.find(wire.SYNC, 1)
    if buf[0] != wire.SYNC:
        return len(buf) if next_sync < 0 else next_sync
    stop = len(buf) if next_sync < 0 else next_sync
    unescaped, i, need = 0, 1, wire.HEADER_SIZE
    while unescaped < need:
        width = 2 if buf[i:i + 1] == bytes((wire.ESCAPE,)) else 1
        if i + width > stop:
            return None if next_sync < 0 else next_sync   # truncated: ends at the next sync
        if unescaped == 0:   # the length byte
            length = buf[i + 1] ^ wire.ESCAPE_XOR if width == 2 else buf[i]
            need = wire.HEADER_SIZE + length + wire.CRC_SIZE
        i += width
        unescaped += 1
    return i


class _Direction:
    """One way through the proxy: cut frames, apply faults, release them when due."""

    def __init__(self, faults: Faults, rng: random.Random) -> None:
        self.faults, self.stats, self.rng = faults, FaultStats(), rng
        self.buf = bytearray()
        self.queue: list[tuple[float, int, bytes]] = []   # (due, order, bytes)
        self._order = 0
        self.out = bytearray()

    def take(self, data: bytes, now: float) -> None:
        self.buf += data
        while self.buf:
            end = frame_end(self.buf)
            if end is None:
                return
            frame = bytes(self.buf[:end])
            del self.buf[:end]
            self._apply(frame, now)

    def _apply(self, frame: bytes, now: float) -> None:
        faults, stats, rng = self.faults, self.stats, self.rng
        stats.frames += 1
        if faults.drop_next > 0:
            faults.drop_next -= 1
            stats.dropped += 1
            return
        if faults.silent or rng.random() < faults.drop:
            stats.dropped += 1
            return
        copies = 2 if rng.random() < faults.duplicate else 1
        stats.duplicated += copies - 1
        for _ in range(copies):
            self._push(now + faults.delay_s, self._corrupt(frame))

    def _corrupt(self, frame: bytes) -> bytes:
        rate, rng = self.faults.flip_rate, self.rng
        if rate <= 0.0 and self.faults.corrupt <= 0.0:
            return frame
        out = bytearray(frame)
        flipped = 0
        for i in range(len(out)):
            if rate > 0.0 and rng.random() < rate:
                out[i] ^= rng.randrange(1, 256)
                flipped += 1
        if rng.random() < self.faults.corrupt:
            out[rng.randrange(len(out))] ^= rng.randrange(1, 256)
            flipped += 1
        if flipped:
            self.stats.corrupted += 1
            self.stats.bytes_flipped += flipped
        return bytes(out)

    def _push(self, due: float, data: bytes) -> None:
        heapq.heappush(self.queue, (due, self._order, data))
        self._order += 1

    def release(self, now: float) -> float | None:
        """Move the frames that are due to the output; returns when the next one is due."""
        while self.queue and self.queue[0][0] <= now:
            self.out += heapq.heappop(self.queue)[2]
        return self.queue[0][0] if self.queue else None


class FaultProxy:
    """A pty for the host, forwarding to and from the board's device with faults; a context
    manager. `to_host` and `to_board` are the two directions' Faults, `stats` their counts."""

    def __init__(self, board_device: str, *, seed: int | None = None,
                 realtime: bool = False, link: str | os.PathLike | None = None) -> None:
        self.board_device = board_device
        self.link = os.fspath(link) if link is not None else None
        # a wire is not scheduled: where permitted, the forwarding thread runs SCHED_FIFO above
        # the board and the host, so that only the faults asked for delay a frame
        self.realtime = realtime
        rng = random.Random(seed)
        self._dirs = {"to_host": _Direction(Faults(), random.Random(rng.random())),
                      "to_board": _Direction(Faults(), random.Random(rng.random()))}
        self.device = ""
        self._fds: dict[str, int] = {}
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._replug = threading.Event()     # asked of the forwarding thread
        self._replugged = threading.Event()  # done by it
        self.hang_ups = 0

    @property
    def to_host(self) -> Faults:
        return self._dirs["to_host"].faults

    @property
    def to_board(self) -> Faults:
        return self._dirs["to_board"].faults

    def stats(self) -> dict[str, FaultStats]:
        return {name: dataclasses.replace(d.stats) for name, d in self._dirs.items()}

    def start(self) -> str:
        try:
            board = os.open(self.board_device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
            tty.setraw(board)
        except OSError as exc:
            raise DriverError(f"fault proxy: cannot open {self.board_device}: {exc}") from exc
        wake_r, wake_w = os.pipe()
        self._fds = {"board": board, "wake_r": wake_r, "wake_w": wake_w}
        self._host_pty()
        self.device = self.link or os.ttyname(self._fds["slave"])
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name="fault-proxy", daemon=True)
        self._thread.start()
        return self.device

    def _host_pty(self) -> None:
        """A new pty for the host (the proxy keeps its slave open too, so that the host's
        opening it never races a pty without a slave); the link points at it."""
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._fds.update(host=master, slave=slave)
        if self.link is not None:
            staging = f"{self.link}.new"
            with contextlib.suppress(FileNotFoundError):
                os.unlink(staging)
            os.symlink(os.ttyname(slave), staging)
            os.replace(staging, self.link)   # the link is never missing, only switched

    def hang_up(self) -> None:
        """Unplug and replug: close the host's pty (its end hangs up: the host sees the device
        disconnected) and offer a new one at the same link. Needs `link`. Faults are kept."""
        if self.link is None:
            raise DriverError("fault proxy: hang_up needs a link path the new pty can take")
        self._replugged.clear()
        self._replug.set()
        os.write(self._fds["wake_w"], b"h")
        if not self._replugged.wait(5.0):
            raise DriverError("fault proxy: the forwarding thread did not hang up")

    def stop(self) -> None:
        if self._thread is not None:
            self._stopping = True
            os.write(self._fds["wake_w"], b"x")
            self._thread.join(5.0)
            self._thread = None
        for fd in self._fds.values():
            os.close(fd)
        self._fds = {}
        if self.link is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.link)

    def __enter__(self) -> "FaultProxy":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # --- the forwarding thread ---------------------------------------------------------------
    def _run(self) -> None:
        if self.realtime:
            self.realtime = request_fifo(REALTIME_PRIORITY)
        fds = self._fds
        selector = selectors.DefaultSelector()
        routes = self._routes(selector)
        selector.register(fds["wake_r"], selectors.EVENT_READ)
        timeout: float | None = None
        while not self._stopping:
            for key, _ in selector.select(timeout):
                if key.fd == fds["wake_r"]:
                    os.read(key.fd, 64)
                    if self._replug.is_set():
                        routes = self._replug_host(selector, routes)
                    continue
                if key.fd not in routes:   # the host pty closed in this same round
                    continue
                name, _ = routes[key.fd]
                try:
                    data = os.read(key.fd, 4096)
                except (BlockingIOError, OSError):   # EIO: nobody holds the other end yet
                    time.sleep(0.001)
                    continue
                self._dirs[name].take(data, time.monotonic())
            timeout = self._flush(routes)
        selector.close()

    def _routes(self, selector) -> dict[int, tuple[str, int]]:
        """Bytes read from a route's fd go through direction `name` and out to its sink."""
        fds = self._fds
        routes = {fds["host"]: ("to_board", fds["board"]), fds["board"]: ("to_host", fds["host"])}
        for fd in routes:
            selector.register(fd, selectors.EVENT_READ)
        return routes

    def _replug_host(self, selector, routes) -> dict[int, tuple[str, int]]:
        for fd in routes:
            selector.unregister(fd)
        os.close(self._fds.pop("host"))
        os.close(self._fds.pop("slave"))
        self._dirs["to_board"].buf.clear()   # a frame cut by the hang-up is gone with it
        self._dirs["to_host"].out.clear()
        self._host_pty()
        self.hang_ups += 1
        self._replug.clear()
        self._replugged.set()
        return self._routes(selector)

    def _flush(self, routes) -> float | None:
        """Write what is due; the selector's time-out until the next frame is due."""
        now, due = time.monotonic(), []
        for name, sink in routes.values():
            direction = self._dirs[name]
            next_due = direction.release(now)
            if direction.out:
                try:
                    written = os.write(sink, direction.out)
                    del direction.out[:written]
                except (BlockingIOError, OSError):
                    pass
            if direction.out:
                due.append(now + 0.001)
            if next_due is not None:
                due.append(next_due)
        return max(0.0, min(due) - now) if due else None


# --- the proxy in a process of its own ---------------------------------------------------------
# In the host's process the forwarding thread shares the host's GIL: a tick that holds it for
# 100 ms would hold the wire too, as no cable does. `ProxyProcess` runs the proxy in its own
# process and steers it over a pipe: one JSON object per line in, one answer per line out.
# (Measured on a loaded 2-core machine: SCHED_FIFO for its thread made the board's reports stall
# more often, not less, so it is off by default.)

class ProxyProcess:
    """`python -m antiswing.drivers.fault_proxy DEVICE`, steered from this process."""

    def __init__(self, board_device: str, *, seed: int | None = None,
                 realtime: bool = False) -> None:
        import subprocess
        import sys

        argv = [sys.executable, "-m", "antiswing.drivers.fault_proxy", board_device]
        argv += ["--seed", str(seed)] if seed is not None else []
        argv += ["--realtime"] if realtime else []
        self._proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True)
        self.device = self._proc.stdout.readline().strip()
        if not self.device:
            self.close()
            raise DriverError(f"fault proxy: could not start on {board_device}")

    def _ask(self, request: dict) -> dict:
        import json

        self._proc.stdin.write(json.dumps(request) + "\n")
        self._proc.stdin.flush()
        return json.loads(self._proc.stdout.readline())

    def set(self, direction: str, **faults) -> None:
        """Change faults of "to_host", "to_board" or "both" directions."""
        names = ("to_host", "to_board") if direction == "both" else (direction,)
        self._ask({name: faults for name in names})

    def stats(self) -> dict[str, dict]:
        return self._ask({})

    def close(self) -> None:
        if self._proc.poll() is None:
            self._proc.stdin.close()
            self._proc.wait(5)

    def __enter__(self) -> "ProxyProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _serve(argv: list[str] | None = None) -> None:
    import argparse
    import json
    import sys

    parser = argparse.ArgumentParser(description="fault-injecting proxy for a board's pty")
    parser.add_argument("device")
    parser.add_argument("--seed", type=int)
    parser.add_argument("--realtime", action="store_true")
    args = parser.parse_args(argv)
    with FaultProxy(args.device, seed=args.seed, realtime=args.realtime) as proxy:
        print(proxy.device, flush=True)
        for line in sys.stdin:
            for name, faults in json.loads(line).items():
                for field, value in faults.items():
                    setattr(getattr(proxy, name), field, value)
            print(json.dumps({name: dataclasses.asdict(stats)
                              for name, stats in proxy.stats().items()}), flush=True)


if __name__ == "__main__":
    _serve()
