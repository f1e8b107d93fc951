"""A UDP fault proxy between the SITL vehicle and the companion, on loopback only.

The SITL sends to the proxy (``--listen udpout:127.0.0.1:PROXY``), the companion listens
(``--connect udpin:127.0.0.1:COMPANION``). One socket is bound at PROXY: datagrams from the
vehicle go to COMPANION, datagrams from the companion go back to the vehicle's address.

Faults (seeded, per direction or both): loss, fixed delay, jitter (uniform extra delay; the
delayed datagrams are kept in a heap released by the loop, which reorders them naturally),
explicit reordering (a datagram held back and sent after the next one), duplication, bursts
(N consecutive datagrams lost) and a cut link (everything dropped from T1 to T2, or from T1 on).

    python scripts/fault_proxy.py --listen 14560 --to 14540 --loss 0.05 --jitter-ms 20
"""

from __future__ import annotations

import argparse
import heapq
import json
import math
import socket
import threading
import time
from dataclasses import dataclass, field

import numpy as np

LOOPBACK = "127.0.0.1"
UP, DOWN = "to_companion", "to_vehicle"  # vehicle -> companion, companion -> vehicle
DIRECTIONS = ("both", UP, DOWN)
HOLD_MAX_S = 0.05  # a datagram held back for reordering goes out at most this late


@dataclass(frozen=True)
class FaultSpec:
    """What the proxy does to the traffic. Times of the cut are seconds from the epoch."""

    loss: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    reorder: float = 0.0  # probability a datagram is held and sent after the next one
    duplicate: float = 0.0
    burst_prob: float = 0.0  # probability per datagram that a burst starts
    burst_len: int = 0  # datagrams lost in one burst
    cut_start_s: float | None = None
    cut_end_s: float | None = None  # None: cut for good once started
    direction: str = "both"
    seed: int = 0

    def __post_init__(self):
        for name in ("loss", "reorder", "duplicate", "burst_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1]")
        if self.delay_ms < 0 or self.jitter_ms < 0 or self.burst_len < 0:
            raise ValueError("delay, jitter and burst length must be >= 0")
        if self.direction not in DIRECTIONS:
            raise ValueError(f"direction must be one of {DIRECTIONS}")

    def applies(self, direction: str) -> bool:
        return self.direction in ("both", direction)


@dataclass
class _DirState:
    rng: np.random.Generator
    burst_left: int = 0
    held: tuple | None = None  # (data, dest, deadline)
    counters: dict = field(default_factory=lambda: dict.fromkeys(
        ("received", "forwarded", "dropped", "duplicated", "delayed", "reordered"), 0))


class FaultProxy:
    """``FaultProxy(listen_port, companion_port, faults)``; ``start()`` / ``stop()``.

    ``counters`` (totals) and ``direction_counters`` (per direction) hold received,
    forwarded (datagrams sent, copies included), dropped, duplicated, delayed, reordered.
    After the queue drains: received + duplicated == forwarded + dropped.
    """

    def __init__(self, listen_port: int, companion_port: int, faults: FaultSpec | None = None):
        self.faults = faults or FaultSpec()
        self.companion = (LOOPBACK, int(companion_port))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind((LOOPBACK, int(listen_port)))
        self.port = self.sock.getsockname()[1]
        self.vehicle: tuple | None = None
        seeds = np.random.SeedSequence(self.faults.seed).spawn(2)
        self._dirs = {UP: _DirState(np.random.default_rng(seeds[0])),
                      DOWN: _DirState(np.random.default_rng(seeds[1]))}
        self._heap: list = []
        self._seq = 0
        self._lock = threading.Lock()
        self._halt = threading.Event()
        self._thread: threading.Thread | None = None
        self.epoch: float | None = None

    # -- control -------------------------------------------------------------------------
    def start(self, epoch: bool = True) -> FaultProxy:
        """Start relaying. With ``epoch=False`` the cut waits for ``mark_epoch()``."""
        if epoch:
            self.mark_epoch()
        self._thread = threading.Thread(target=self._run, name="fault-proxy", daemon=True)
        self._thread.start()
        return self

    def mark_epoch(self) -> None:
        """Time zero of the cut window (e.g. when the flight starts)."""
        self.epoch = time.monotonic()

    def stop(self) -> None:
        self._halt.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self.sock.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    @property
    def pending(self) -> int:
        with self._lock:
            return len(self._heap) + sum(d.held is not None for d in self._dirs.values())

    @property
    def direction_counters(self) -> dict:
        with self._lock:
            return {k: dict(d.counters) for k, d in self._dirs.items()}

    @property
    def counters(self) -> dict:
        per = self.direction_counters
        return {k: per[UP][k] + per[DOWN][k] for k in per[UP]}

    # -- the loop ------------------------------------------------------------------------
    def _run(self) -> None:
        while not self._halt.is_set():
            now = time.monotonic()
            self._release(now)
            with self._lock:
                wait = 0.02
                if self._heap:
                    wait = min(wait, self._heap[0][0] - now)
                for d in self._dirs.values():
                    if d.held is not None:
                        wait = min(wait, d.held[2] - now)
            self.sock.settimeout(max(wait, 1e-4))
            try:
                data, addr = self.sock.recvfrom(65536)
            except (TimeoutError, BlockingIOError):
                continue
            except OSError:
                if self._halt.is_set():
                    return
                continue
            if addr == self.companion:
                if self.vehicle is None:
                    continue  # nowhere to send it yet
                self._handle(DOWN, data, self.vehicle, time.monotonic())
            elif addr[0] == LOOPBACK:
                self.vehicle = addr
                self._handle(UP, data, self.companion, time.monotonic())

    def _cut(self, now: float) -> bool:
        f = self.faults
        if f.cut_start_s is None or self.epoch is None:
            return False
        t = now - self.epoch
        return t >= f.cut_start_s and (f.cut_end_s is None or t < f.cut_end_s)

    def _handle(self, direction: str, data: bytes, dest: tuple, now: float) -> None:
        f, d = self.faults, self._dirs[direction]
        with self._lock:
            d.counters["received"] += 1
            if not f.applies(direction):
                self._send(d, data, dest)
                return
            rng = d.rng
            drop = self._cut(now)
            if not drop and d.burst_left > 0:
                d.burst_left -= 1
                drop = True
            if not drop and f.burst_len > 0 and rng.random() < f.burst_prob:
                d.burst_left = f.burst_len - 1
                drop = True
            if not drop and rng.random() < f.loss:
                drop = True
            if drop:
                d.counters["dropped"] += 1
                return
            copies = 1
            if f.duplicate > 0 and rng.random() < f.duplicate:
                copies = 2
                d.counters["duplicated"] += 1
            for _ in range(copies):
                delay = f.delay_ms
                if f.jitter_ms > 0:
                    delay += rng.uniform(0.0, f.jitter_ms)
                if delay > 0:
                    d.counters["delayed"] += 1
                    self._seq += 1
                    heapq.heappush(self._heap, (now + delay / 1000.0, self._seq, direction,
                                                data, dest))
                elif f.reorder > 0 and d.held is None and rng.random() < f.reorder:
                    d.counters["reordered"] += 1
                    d.held = (data, dest, now + HOLD_MAX_S)
                else:
                    self._send(d, data, dest)

    def _send(self, d: _DirState, data: bytes, dest: tuple) -> None:
        """Send one datagram (lock held); a datagram held back for reordering follows it."""
        try:
            self.sock.sendto(data, dest)
            d.counters["forwarded"] += 1
        except OSError:
            d.counters["dropped"] += 1  # e.g. nobody listening yet: the datagram is lost
        if d.held is not None:
            held, d.held = d.held, None
            self._send(d, held[0], held[1])

    def _release(self, now: float) -> None:
        with self._lock:
            while self._heap and self._heap[0][0] <= now:
                _, _, direction, data, dest = heapq.heappop(self._heap)
                self._send(self._dirs[direction], data, dest)
            for d in self._dirs.values():
                if d.held is not None and d.held[2] <= now:
                    held, d.held = d.held, None
                    self._send(d, held[0], held[1])


def _parse(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--listen", type=int, required=True, help="proxy port (SITL sends here)")
    p.add_argument("--to", type=int, required=True, help="companion port (udpin)")
    p.add_argument("--loss", type=float, default=0.0, help="loss probability")
    p.add_argument("--delay-ms", type=float, default=0.0, help="fixed delay")
    p.add_argument("--jitter-ms", type=float, default=0.0, help="uniform extra delay 0..J ms")
    p.add_argument("--reorder", type=float, default=0.0,
                   help="probability a datagram is sent after the next one")
    p.add_argument("--duplicate", type=float, default=0.0, help="duplication probability")
    p.add_argument("--burst-prob", type=float, default=0.0, help="burst start probability")
    p.add_argument("--burst-len", type=int, default=0, help="datagrams lost per burst")
    p.add_argument("--cut-at", type=float, default=None, help="cut the link at T1 s")
    p.add_argument("--cut-until", type=float, default=None,
                   help="restore it at T2 s (default: never)")
    p.add_argument("--direction", choices=DIRECTIONS, default="both")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=float, default=math.inf, help="stop after S seconds")
    p.add_argument("--stats-every", type=float, default=5.0, help="print counters every S s")
    return p.parse_args(argv)


def main(argv=None) -> int:
    a = _parse(argv)
    spec = FaultSpec(loss=a.loss, delay_ms=a.delay_ms, jitter_ms=a.jitter_ms, reorder=a.reorder,
                     duplicate=a.duplicate, burst_prob=a.burst_prob, burst_len=a.burst_len,
                     cut_start_s=a.cut_at, cut_end_s=a.cut_until, direction=a.direction,
                     seed=a.seed)
    proxy = FaultProxy(a.listen, a.to, spec).start()
    print(f"fault proxy: 127.0.0.1:{proxy.port} <-> 127.0.0.1:{a.to} {spec}", flush=True)
    t_end = time.monotonic() + a.duration
    next_stats = time.monotonic() + a.stats_every
    try:
        while (now := time.monotonic()) < t_end:
            time.sleep(min(0.2, max(t_end - now, 0.0)))
            if now >= next_stats:
                print(json.dumps(proxy.counters), flush=True)
                next_stats = now + a.stats_every
    except KeyboardInterrupt:
        pass
    finally:
        proxy.stop()
    print(json.dumps(proxy.counters), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
