"""pyzmq (PAIR over ipc://) as a benchmark transport (the ``bench`` extra)."""

from __future__ import annotations

from .transport_mp import BytesEnd


class ZmqEnd(BytesEnd):
    def __init__(self, cfg, side):
        import zmq

        super().__init__(cfg)
        self.ctx = zmq.Context()
        self.sock = self.ctx.socket(zmq.PAIR)
        (self.sock.bind if side == "A" else self.sock.connect)(cfg["endpoint"])
        self.big = cfg["nbytes"] > 65536  # zero-copy send only pays off for large messages

    def _put(self, msg):
        self.sock.send(msg, copy=not self.big)

    def _get(self):
        return self.sock.recv(copy=True)

    def close(self, owner):
        self.sock.close(linger=0)
        self.ctx.term()
