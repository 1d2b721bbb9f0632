"""avsn-bench-latency: the block protocol against other transports, on the same payloads.

(``avsn.benchmarks.latency``, split by transport: ``transport_*.py``, ``pairs``, ``stages``, ``report``.)

What is measured (all times CLOCK_MONOTONIC, comparable across processes):

* one-way latency: the sender stamps ``t0`` just before it hands the payload to the transport;
  the receiver, in another process, takes ``t1`` when it holds its own copy of the payload
  (``Block.read`` done, ``Queue.get`` / ``recv_bytes`` / ``recv`` returned, iceoryx2 sample copied
  out). One-way = t1 - t0.
* round trip (ping-pong): the receiver sends the payload straight back on a second channel; the
  sender takes ``t2`` when it holds its copy of the echo. RTT = t2 - t0.
* two schedules: ``paced`` (open loop: ping k leaves at t_start + k / rate, whatever happened
  before; the sender waits for each echo, and ``late`` counts pings that left after their slot)
  and ``back-to-back`` (the next ping leaves as soon as the echo is in).
* payloads: 64 B, the size of ``r1_observation``, the size of ``fisheye_frame``, 8 MiB. Our
  blocks carry the real multi-field layouts of those two blocks; the byte transports carry the same
  number of bytes.
* transports: our blocks, ``multiprocessing.Queue``, ``multiprocessing.Pipe`` (send_bytes), and
  with the ``bench`` extra the iceoryx2 Python binding (publish-subscribe, Slice[c_uint8]) and
  pyzmq (PAIR over ipc://). Missing ones are reported as skipped.
* a receiver that polls (blocks, iceoryx2) waits by ``spin`` (busy loop), ``yield``
  (sched_yield) or ``sleep`` (50 us); Queue, Pipe and zmq block in the kernel.
* the receiving process is started with multiprocessing's spawn context, because a
  ``multiprocessing.Queue`` or ``Pipe`` can only be handed to a child that way (pickled by
  multiprocessing itself, at start); results come back msgpack-encoded.

Also: ``copy`` (write + read of fisheye_frame in one process against two np.copyto of the same
bytes), ``detect`` (how fast the supervisor notices a SIGKILLed and a SIGSTOPped role) and
``pipeline`` (per-stage capture_ns -> publish_ns latency of a running graph).
Results print as a table and, with ``--json PATH``, as JSON.
"""
