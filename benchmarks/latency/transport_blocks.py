"""Our blocks as a benchmark transport: a ping block and a pong block."""

from __future__ import annotations

from avsn.runtime.block import Block, PollMode

from .payloads import fill, renamed


class BlocksEnd:
    """Ping block (A writes, B reads) and pong block (B writes, A reads)."""

    def __init__(self, cfg, side):
        self.cfg = cfg
        ping, pong = renamed(cfg["spec"], "ping"), renamed(cfg["spec"], "pong")
        make = Block.create if side == "A" else Block.attach
        self.ping, self.pong = make(ping, cfg["run_id"]), make(pong, cfg["run_id"])
        self.rx, self.tx = (self.pong, self.ping) if side == "A" else (self.ping, self.pong)
        self.data = fill(cfg["spec"])
        self.seen = 0
        self.snap = None
        self.mode = PollMode.parse(cfg["wait"])  # futex: sleep in the kernel until the write

    def send(self, k, t0, payload=None):
        self.tx.write(self.data if payload is None else payload, capture_ns=t0, frame_id=k)

    def recv(self):
        rx = self.rx
        while not rx.wait_newer(self.seen, 1.0, self.mode):
            pass
        self.seen = rx.publish_count
        self.snap = rx.read(out=self.snap)
        return self.snap.frame_id, self.snap.capture_ns, self.snap.data

    def close(self, owner):
        for b in (self.ping, self.pong):
            b.close()
            if owner:
                b.unlink()
