"""Multi-process stress: a writer at full rate, several readers, zero torn snapshots accepted.

The writer fills every element of a 64 KiB field with a value derived from the write counter and
the element index (precomputed for k mod 16, so the writer does nothing but write), and stamps the
counter as frame_id, capture_ns, head and tail; a reader checks the whole snapshot against the
counter it carries. The block has 2 slots (the least the protocol allows): the writer reuses the
slot a reader copies after a single other write, the hardest case for the seqlock. A torn copy
(half of one write, half of another, or meta from one write and data from another) cannot pass.
The retry counters prove that the readers really did overlap writes.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

from runtime_helpers import sweep, unique_run_id

from avsn.runtime import Block, build_block_spec

N_WORDS = 8192  # 64 KiB of uint64: a copy is long enough to be overlapped
FIELDS = [("head", "uint64", ()), ("x", "uint64", (N_WORDS,)), ("tail", "uint64", ())]
SPEC_ARGS = f"('stress', {FIELDS!r})"
SPEC_KW = "writer='w', max_age_ms=1000, slots=2"

WRITER = f"""
import numpy as np, sys
from avsn.runtime import Block, build_block_spec
spec = build_block_spec(*{SPEC_ARGS}, {SPEC_KW})
stop = Block.attach(build_block_spec('stop', [('x', 'int8', ())], writer='t', max_age_ms=1000), sys.argv[1])
b = Block.attach(spec, sys.argv[1])
j = np.arange({N_WORDS}, dtype=np.uint64)
patterns = [np.uint64(m) * np.uint64(1000003) + j for m in range(16)]
k = 0
while True:
    k += 1
    x = patterns[k % 16]
    b.write({{'head': np.uint64(k), 'x': x, 'tail': np.uint64(k)}}, capture_ns=k, frame_id=k)
    if k % 64 == 0 and stop.publish_count:
        break
print(k)
"""

READER = f"""
import json, numpy as np, sys
from avsn.runtime import Block, build_block_spec
spec = build_block_spec(*{SPEC_ARGS}, {SPEC_KW})
b = Block.attach(spec, sys.argv[1], max_retries=1000)
j = np.arange({N_WORDS}, dtype=np.uint64)
mult = np.uint64(1000003)
n_reads, torn, empty, distinct, last = 0, 0, 0, 0, -1
while n_reads < int(sys.argv[2]):
    s = b.read()
    if s is None:
        empty += 1
        continue
    n_reads += 1
    k = s.frame_id
    ok = (s.capture_ns == k and int(s.data['head']) == k and int(s.data['tail']) == k
          and np.array_equal(s.data['x'], np.uint64(k % 16) * mult + j))
    torn += not ok
    distinct += k != last
    last = k
print(json.dumps(dict(reads=n_reads, torn=torn, retries=b.retries, failures=b.failures,
                      empty=empty, distinct=distinct)))
"""


def test_concurrent_readers_never_accept_a_torn_snapshot():
    run_id = unique_run_id("stress")
    spec = build_block_spec("stress", FIELDS, writer="w", max_age_ms=1000, slots=2)
    stop_spec = build_block_spec("stop", [("x", "int8", ())], writer="t", max_age_ms=1000)
    n_readers, reads_each = 3, 35_000
    owner = Block.create(spec, run_id)
    stop = Block.create(stop_spec, run_id)
    procs = []
    try:
        writer = subprocess.Popen([sys.executable, "-c", WRITER, run_id], stdout=subprocess.PIPE, text=True)
        while owner.publish_count == 0:
            time.sleep(0.001)
        readers = [
            subprocess.Popen(
                [sys.executable, "-c", READER, run_id, str(reads_each)], stdout=subprocess.PIPE, text=True
            )
            for _ in range(n_readers)
        ]
        procs = [writer, *readers]
        results = [json.loads(p.communicate(timeout=120)[0]) for p in readers]
        stop.write({"x": 1})
        writes = int(writer.communicate(timeout=30)[0])
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
        owner.close()
        stop.close()
        sweep(run_id)
    print("stress:", writes, "writes;", results)
    total_reads = sum(r["reads"] for r in results)
    assert total_reads >= 100_000
    assert sum(r["torn"] for r in results) == 0
    # contention really happened: readers retried copies that overlapped a write
    assert sum(r["retries"] for r in results) > 0, results
    assert sum(r["failures"] for r in results) == 0
    # and the writer really was running throughout (readers saw many distinct writes)
    assert writes > 1000 and all(r["distinct"] > 100 for r in results), (writes, results)
