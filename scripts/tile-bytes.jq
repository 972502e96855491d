# One Markdown row of a `swarm-lab launch --json` summary for docs/benchmarks.md "Spatial interest":
# success, maps identical, rounds, payload bytes sent and received per drone per tick, messages received
# per drone per tick, CPU per drone, propagation p50/p99, wall.
def per_tick(f): ([.drones[] | f] | add) / ([.drones[] | (.rounds | if . < 1 then 1 else . end)] | add);
[ (.agents | tostring),
  (if .success then "yes" else "no" end), (if .maps_identical then "yes" else "no" end),
  (.rounds_to_target // "-" | tostring),
  (.bytes_per_drone_per_tick | round | tostring),
  (per_tick(.bytes_received) | round | tostring),
  (per_tick(.messages_received) * 10 | round / 10 | tostring),
  ((.cpu_per_drone // 0) * 1000 | round / 10 | tostring) + "%",
  ((.latency_p50_ms // 0) * 10 | round / 10 | tostring) + " / " + ((.latency_p99_ms // 0) * 10 | round / 10 | tostring) + " ms",
  (.wall_s | round | tostring) + " s"
] | "| " + join(" | ") + " |"
