#!/usr/bin/env python3
"""The table of scripts/multihop.sh: one row per radio range, map and zenoh mode, from OUT/*.json.

Usage: scripts/multihop-table.py OUT

"Re-flown cells" is moves minus the distinct cells anyone's map holds as searched (re-searching and
duplicate chases together). "Received per message sent per peer" is all drones' received messages over
(N - 1) x their sent ones: about 1.17 with every drone in reach, more means copies arrived twice.
"Impersonations" are messages under a key no drone publishes that the drones' key check dropped.
"Radio latency" is over every batch of link changes of the row's missions: from the first state's arrival
at the radio to its nftables rules applied (OUT/NAME/radio-link-changes.latency, microseconds).
"""
import glob
import json
import os
import statistics
import sys


def median(xs):
    return statistics.median(xs) if xs else None


def nearest_rank(xs, p):
    if not xs:
        return None
    xs = sorted(xs)
    k = max(1, -(-len(xs) * p // 100))
    return xs[int(k) - 1]


def fmt(x, nd=0):
    if x is None:
        return "-"
    return f"{x:.{nd}f}" if nd else f"{round(x):d}"


def mission(path):
    s = json.load(open(path))
    name = os.path.basename(path)[: -len(".json")]
    mode, r, rest = name.split("-", 2)
    mp, seed = rest.rsplit("-", 1)
    drones = s.get("drones", [])
    n = s.get("agents", len(drones))
    union = 0
    for d in drones:
        if d.get("searched_bits"):
            union |= int(d["searched_bits"], 16)
    sent = sum(d.get("messages_sent", 0) for d in drones)
    recv = sum(d.get("messages_received", 0) for d in drones)
    lat = []
    lf = os.path.join(os.path.dirname(path), name, "radio-link-changes.latency")
    if os.path.exists(lf):
        lat = [int(line.split()[0]) / 1000.0 for line in open(lf) if line.strip()]
    load = None
    lp = os.path.join(os.path.dirname(path), name + ".load")
    if os.path.exists(lp):
        load = float(open(lp).read().strip())
    dropped = [d.get("dropped", {}) for d in drones]
    rate = sum(x.get("rate_limited", 0) for x in dropped)
    imp = sum(x.get("impersonation", 0) for x in dropped)
    return {
        "key": (float(r), mp, mode),
        "seed": int(seed),
        "success": s.get("success", False),
        "rounds": s.get("rounds_to_target"),
        "last": s.get("rounds_to_target_max"),
        "identical": s.get("maps_identical", False),
        "reflown": sum(s.get("moves", [])) - bin(union).count("1"),
        "bpt": s.get("bytes_per_drone_per_tick"),
        "cpu": s.get("cpu_per_drone"),
        "links": s.get("link_changes"),
        "wall": s.get("wall_s"),
        "synced": sum(1 for d in drones if d.get("stopped_by") == "synced"),
        "drones": len(drones),
        "ratio": recv / ((n - 1) * sent) if sent and n > 1 else None,
        "rate": rate,
        "imp": imp,
        "lat": lat,
        "load": load,
        "mode_seen": s.get("zenoh_mode"),
    }


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "out/multihop"
    rows = {}
    for p in sorted(glob.glob(os.path.join(out, "*.json"))):
        m = mission(p)
        rows.setdefault(m["key"], []).append(m)
    print("| R | map | mode | runs (seeds) | success | rounds to target, median (range) | last drone, median "
          "| maps identical | re-flown cells, median | bytes/drone/tick, median | CPU/drone, median "
          "| link changes, median | wall s, median | drones stopped synced "
          "| received per message sent per peer, median (max) | inputs dropped by the rate limit, total "
          "| impersonations dropped, total "
          "| radio latency p50 / p99 ms (changes) | load at start |")
    print("| " + " | ".join(["---"] * 19) + " |")
    for (r, mp, mode), ms in sorted(rows.items()):
        ms.sort(key=lambda m: m["seed"])
        rounds = [m["rounds"] for m in ms if m["rounds"] is not None]
        ratio = [m["ratio"] for m in ms if m["ratio"] is not None]
        lat = [x for m in ms for x in m["lat"]]
        loads = [m["load"] for m in ms if m["load"] is not None]
        cpu = [m["cpu"] for m in ms if m["cpu"] is not None]
        cells = [
            fmt(r), mp, mode,
            f"{len(ms)} ({','.join(str(m['seed']) for m in ms)})",
            f"{sum(m['success'] for m in ms)}/{len(ms)}",
            f"{fmt(median(rounds))} ({min(rounds)}-{max(rounds)})" if rounds else "-",
            fmt(median([m["last"] for m in ms if m["last"] is not None])),
            f"{sum(m['identical'] for m in ms)}/{len(ms)}",
            fmt(median([m["reflown"] for m in ms])),
            fmt(median([m["bpt"] for m in ms if m["bpt"] is not None])),
            f"{median(cpu) * 100:.2f}%" if cpu else "-",
            fmt(median([m["links"] for m in ms if m["links"] is not None])),
            fmt(median([m["wall"] for m in ms]), 1),
            f"{sum(m['synced'] for m in ms)}/{sum(m['drones'] for m in ms)}",
            f"{median(ratio):.2f} ({max(ratio):.2f})" if ratio else "-",
            str(sum(m["rate"] for m in ms)),
            str(sum(m["imp"] for m in ms)),
            f"{fmt(median(lat), 1)} / {fmt(nearest_rank(lat, 99), 1)} ({len(lat)})" if lat else "-",
            f"{min(loads):.1f}-{max(loads):.1f}" if loads else "-",
        ]
        print("| " + " | ".join(cells) + " |")
    paired(rows)


def paired(rows):
    """Router mode against peer mode, paired by range, map and seed: how often router mode reached the
    target sooner or later, and the median ratios of rounds and of re-flown cells."""
    by = {}
    for (r, mp, mode), ms in rows.items():
        for m in ms:
            by.setdefault((r, mp, m["seed"]), {})[mode] = m
    for r in sorted({k[0] for k in by}):
        pairs = [v for k, v in by.items() if k[0] == r and "peer" in v and "router" in v
                 and v["peer"]["rounds"] and v["router"]["rounds"]]
        if not pairs:
            continue
        sooner = sum(v["router"]["rounds"] < v["peer"]["rounds"] for v in pairs)
        later = sum(v["router"]["rounds"] > v["peer"]["rounds"] for v in pairs)
        rounds = median([v["router"]["rounds"] / v["peer"]["rounds"] for v in pairs])
        reflown = median([v["router"]["reflown"] / max(1, v["peer"]["reflown"]) for v in pairs])
        print(f"\nR = {fmt(r)}: {len(pairs)} pairs; router mode sooner in {sooner}, later in {later}; "
              f"median router/peer rounds {rounds:.2f}x, re-flown cells {reflown:.2f}x")


if __name__ == "__main__":
    main()
