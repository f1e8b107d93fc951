"""The UDP fault proxy of scripts/fault_proxy.py on loopback: a sender plays the vehicle, a
receiver the companion."""

from __future__ import annotations

import socket
import struct
import threading
import time

import pytest
from flight_harness import load_fault_proxy

fault_proxy = load_fault_proxy()
FaultProxy, FaultSpec = fault_proxy.FaultProxy, fault_proxy.FaultSpec


def _udp(port: int = 0) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    s.bind(("127.0.0.1", port))
    return s


class Rig:
    """vehicle socket -> proxy -> companion socket; what arrives is (seq, delay_s)."""

    def __init__(self, spec: FaultSpec):
        self.vehicle, self.comp = _udp(), _udp()
        self.proxy = FaultProxy(0, self.comp.getsockname()[1], spec).start()
        self.dest = ("127.0.0.1", self.proxy.port)
        self.got: list[tuple[int, float]] = []
        self.comp.settimeout(0.02)
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._recv, daemon=True)
        self._thread.start()

    def _recv(self):
        while not self._halt.is_set():
            try:
                data = self.comp.recv(64)
            except OSError:
                continue
            seq, sent = struct.unpack("<Id", data)
            self.got.append((seq, time.monotonic() - sent))

    def send(self, n: int, gap_s: float = 0.0):
        for i in range(n):
            self.vehicle.sendto(struct.pack("<Id", i, time.monotonic()), self.dest)
            if gap_s:
                time.sleep(gap_s)
            elif i % 50 == 49:
                time.sleep(0.001)  # let the proxy keep up: no loss of our own

    def settle(self, timeout: float = 2.0):
        deadline = time.monotonic() + timeout
        last = -1
        while time.monotonic() < deadline:
            time.sleep(0.05)
            c = self.proxy.counters
            done = c["forwarded"] + c["dropped"]
            if self.proxy.pending == 0 and done == last and len(self.got) >= c["forwarded"]:
                return
            last = done

    def close(self):
        self._halt.set()
        self._thread.join(1)
        self.proxy.stop()
        self.vehicle.close()
        self.comp.close()


@pytest.fixture
def rig():
    made = []

    def make(**kw):
        r = Rig(FaultSpec(**kw))
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


def _adds_up(c):
    assert c["received"] + c["duplicated"] == c["forwarded"] + c["dropped"]


def test_clean_link_relays_both_ways(rig):
    r = rig()
    r.send(100)
    r.settle()
    assert sorted(s for s, _ in r.got) == list(range(100))
    r.comp.sendto(b"back", r.dest)  # the companion answers: it goes to the vehicle's address
    r.vehicle.settimeout(1.0)
    assert r.vehicle.recv(16) == b"back"
    _adds_up(r.proxy.counters)


def test_loss_rate_is_close_to_the_requested_one(rig):
    r = rig(loss=0.2, seed=7)
    r.send(2000)
    r.settle()
    c = r.proxy.counters
    assert c["received"] == 2000
    assert abs(c["dropped"] / 2000 - 0.2) < 0.03
    assert len(r.got) == c["forwarded"] == 2000 - c["dropped"]
    _adds_up(c)


def test_same_seed_same_losses(rig):
    lost = []
    for _ in range(2):
        r = rig(loss=0.1, seed=3)
        r.send(300)
        r.settle()
        lost.append(set(range(300)) - {s for s, _ in r.got})
    assert lost[0] == lost[1] and lost[0]


def test_duplication(rig):
    r = rig(duplicate=0.1, seed=1)
    r.send(1000)
    r.settle()
    c = r.proxy.counters
    assert 60 < c["duplicated"] < 140
    assert len(r.got) == 1000 + c["duplicated"]
    assert {s for s, _ in r.got} == set(range(1000))
    _adds_up(c)


def test_jitter_delays_within_bounds_and_reorders(rig):
    r = rig(delay_ms=5, jitter_ms=20, seed=2)
    r.send(300, gap_s=0.001)
    r.settle()
    delays = [d for _, d in r.got]
    assert len(delays) == 300
    assert min(delays) >= 0.005
    assert max(delays) < 0.025 + 0.015  # scheduling slack
    seqs = [s for s, _ in r.got]
    assert seqs != sorted(seqs)  # datagrams overtook each other
    c = r.proxy.counters
    assert c["delayed"] == 300
    _adds_up(c)


def test_explicit_reordering(rig):
    r = rig(reorder=0.2, seed=4)
    r.send(500, gap_s=0.0002)
    r.settle()
    seqs = [s for s, _ in r.got]
    assert sorted(seqs) == list(range(500))
    swaps = sum(a > b for a, b in zip(seqs, seqs[1:], strict=False))
    assert swaps > 30 and r.proxy.counters["reordered"] > 30


def test_bursts_lose_consecutive_datagrams(rig):
    r = rig(burst_prob=0.01, burst_len=10, seed=5)
    r.send(2000)
    r.settle()
    got = {s for s, _ in r.got}
    lost = sorted(set(range(2000)) - got)
    assert lost
    runs, start = [], lost[0]
    for a, b in zip(lost, lost[1:] + [None], strict=False):
        if b != a + 1:
            runs.append(a - start + 1)
            start = b
    assert all(n % 10 == 0 for n in runs[:-1])  # whole bursts (back-to-back ones merge)
    _adds_up(r.proxy.counters)


def test_cut_drops_everything_in_its_window(rig):
    r = rig(cut_start_s=0.2, cut_end_s=0.5)
    t0 = r.proxy.epoch
    sent_at = {}
    for i in range(70):  # 10 ms apart: 0 .. 0.7 s
        sent_at[i] = time.monotonic() - t0
        r.vehicle.sendto(struct.pack("<Id", i, time.monotonic()), r.dest)
        time.sleep(0.01)
    r.settle()
    got = {s for s, _ in r.got}
    margin = 0.01
    for i, t in sent_at.items():
        if 0.2 + margin < t < 0.5 - margin:
            assert i not in got
        elif t < 0.2 - margin or t > 0.5 + margin:
            assert i in got
    _adds_up(r.proxy.counters)


def test_cut_for_good_and_one_direction_only(rig):
    r = rig(cut_start_s=0.0, direction="to_vehicle")
    r.send(20)
    r.settle()
    assert len(r.got) == 20  # vehicle -> companion untouched
    r.comp.sendto(b"lost", r.dest)
    r.vehicle.settimeout(0.2)
    with pytest.raises(socket.timeout):
        r.vehicle.recv(16)
    per = r.proxy.direction_counters
    assert per["to_vehicle"]["dropped"] == 1 and per["to_companion"]["dropped"] == 0


def test_bad_specs_are_refused():
    with pytest.raises(ValueError):
        FaultSpec(loss=1.5)
    with pytest.raises(ValueError):
        FaultSpec(direction="sideways")
