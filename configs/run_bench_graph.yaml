# The benchmark graph: test-pattern source -> relay_1 -> relay_2 -> sink (runtime/bench_graph.py).
# The default run of `avsn-supervisor start` until the simulator graph lands.
# Frame size = the shape of bench_frame.image below; rate = source.rate_hz.
clock: realtime          # or lockstep: the source waits for the sink's answer to each frame

roles:
  - {name: source, kind: test_pattern, rate_hz: 30, params: {output: bench_frame, answer: bench_answer}}
  - {name: relay_1, kind: relay, params: {input: bench_frame, output: bench_relay_1}}
  - {name: relay_2, kind: relay, params: {input: bench_relay_1, output: bench_relay_2}}
  - {name: sink, kind: sink, params: {input: bench_relay_2, answer: bench_answer}}

blocks:
  bench_frame:
    writer: source
    max_age_ms: 200
    fields: {image: {dtype: uint8, shape: [240, 320, 3]}}
  bench_relay_1:
    writer: relay_1
    max_age_ms: 200
    fields: {image: {dtype: uint8, shape: [240, 320, 3]}}
  bench_relay_2:
    writer: relay_2
    max_age_ms: 200
    fields: {image: {dtype: uint8, shape: [240, 320, 3]}}
  bench_answer:
    writer: sink
    max_age_ms: 200
    fields:
      answered_frame_id: {dtype: int64, shape: []}
      latency_ms: {dtype: float32, shape: [], doc: "capture_ns -> sink's copy done"}
      frames_seen: {dtype: int64, shape: []}
      frames_skipped: {dtype: int64, shape: []}
      verify_failures: {dtype: int64, shape: []}

restart: {max_restarts: 5, window_s: 60, backoff_initial_s: 0.2, backoff_max_s: 5}
