"""The iceoryx2 Python binding (publish-subscribe, Slice[c_uint8]) as a benchmark transport."""

from __future__ import annotations

import ctypes

import numpy as np

from .payloads import HDR, poll_waiter
from .transport_mp import BytesEnd


class Iceoryx2End(BytesEnd):
    def __init__(self, cfg, side):
        import iceoryx2 as iox2

        super().__init__(cfg)
        iox2.set_log_level(iox2.LogLevel.Error)
        n = cfg["nbytes"]
        self.n = n
        self.node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)

        def service(name):
            return (
                self.node.service_builder(iox2.ServiceName.new(name))
                .publish_subscribe(iox2.Slice[ctypes.c_uint8])
                .open_or_create()
            )

        ping, pong = service(cfg["service"] + "-ping"), service(cfg["service"] + "-pong")
        tx_s, rx_s = (ping, pong) if side == "A" else (pong, ping)
        self.pub = tx_s.publisher_builder().initial_max_slice_len(n).create()
        self.sub = rx_s.subscriber_builder().create()
        self.out = np.empty(n, np.uint8)
        self.wait = poll_waiter(cfg["wait"])

    def send(self, k, t0, payload=None):
        src = self._stamp(k, t0) if payload is None else payload
        sample = self.pub.loan_slice_uninit(self.n)
        ctypes.memmove(sample.payload_ptr, (ctypes.c_char * self.n).from_buffer(src), self.n)
        sample.assume_init().send()

    def recv(self):
        while True:
            sample = self.sub.receive()
            if sample is not None:
                break
            self.wait()
        ctypes.memmove(self.out.ctypes.data, sample.payload_ptr, self.n)
        del sample  # hand the chunk back to the publisher
        k, t0 = HDR.unpack_from(self.out, 0)
        return k, t0, self.out

    def close(self, owner):
        del self.pub, self.sub, self.node
