"""multiprocessing.Queue and Pipe (send_bytes) as benchmark transports."""

from __future__ import annotations

import numpy as np

from .payloads import HDR


class BytesEnd:
    """Common part of the byte transports: a bytearray payload with (k, t0) in front."""

    def __init__(self, cfg):
        self.buf = bytearray(
            np.random.default_rng(0).integers(0, 255, cfg["nbytes"], dtype=np.uint8).tobytes()
        )

    def _stamp(self, k, t0):
        HDR.pack_into(self.buf, 0, k, t0)
        return self.buf

    # a transport supplies only how bytes go out and come in
    def _put(self, msg):
        raise NotImplementedError

    def _get(self):
        raise NotImplementedError

    def send(self, k, t0, payload=None):
        self._put(self._stamp(k, t0) if payload is None else payload)

    def recv(self):
        msg = self._get()
        k, t0 = HDR.unpack_from(msg, 0)
        return k, t0, msg

    def close(self, owner):
        pass


class QueueEnd(BytesEnd):
    def __init__(self, cfg, side):
        super().__init__(cfg)
        q_ping, q_pong = cfg["objs"]
        self.tx, self.rx = (q_ping, q_pong) if side == "A" else (q_pong, q_ping)

    def _put(self, msg):
        self.tx.put(msg)

    def _get(self):
        return self.rx.get()


class PipeEnd(BytesEnd):
    def __init__(self, cfg, side):
        super().__init__(cfg)
        self.conn = cfg["objs"][0 if side == "A" else 1]

    def _put(self, msg):
        self.conn.send_bytes(msg)

    def _get(self):
        return self.conn.recv_bytes()
