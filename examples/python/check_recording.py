#!/usr/bin/env python3
"""Check an rtob-log recording with independent readers: the `mcap` package (with CRC
validation) for the MCAP file and the csv module for the CSV file.

    python check_recording.py REC.mcap REC.csv [--estimates N]

Exits non-zero, with a reason, on any inconsistency. With --estimates N the recording must
hold exactly N estimate messages with consecutive cycles (no sample lost).
"""

import argparse
import csv
import json
import sys

from mcap.reader import make_reader


def check_mcap(path: str, estimates) -> list:
    counts = {}
    cycles = []
    arms = []
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        assert header.library.startswith("rtobd rtob-log"), header.library
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None, "no summary section"
        stats = summary.statistics
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema", schema.encoding
            json.loads(schema.data)  # the schema itself is valid JSON
            assert channel.message_encoding == "json"
            body = json.loads(message.data)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/rtobd/estimate":
                assert body["layout_version"] == 3, body["layout_version"]
                assert isinstance(body["arms"], list)
                assert len(body["axes"]) >= 1
                assert set(body["axes"][0]) >= {"rtob_nm", "dob_nm", "position_rad"}
                cycles.append(body["cycle"])
                arms.append(body["arms"])
    # Indexed access (what Foxglove uses to seek): chunk indexes and a topic query.
    assert summary.chunk_indexes, "no chunk indexes"
    with open(path, "rb") as f:
        status_only = sum(1 for _ in make_reader(f).iter_messages(topics=["/rtobd/status"]))
    assert status_only == counts.get("/rtobd/status", 0), (status_only, counts)
    n = counts.get("/rtobd/estimate", 0)
    assert n >= 1, "no estimate message"
    if estimates is not None:
        assert n == estimates, f"{n} estimate messages, expected {estimates}"
        gaps = [(a, b) for a, b in zip(cycles, cycles[1:]) if b != a + 1]
        assert not gaps, f"cycles not consecutive, first gaps {gaps[:5]}"
    assert stats.message_count == sum(counts.values()), (stats.message_count, counts)
    assert cycles == sorted(cycles), "estimate cycles not increasing"
    print(
        f"mcap ok: {counts}, {len(summary.chunk_indexes)} chunks, "
        f"statistics message_count {stats.message_count}"
    )
    return cycles, arms


def check_csv(path: str, mcap_cycles: list, mcap_arms: list) -> None:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows, "no CSV rows"
    first = list(rows[0])
    assert first[:5] == ["t_s", "monotonic_ns", "cycle", "mode", "fault_flags"], first[:6]
    assert first[5] == "axis0_position_rad", first[5]
    cycles = [int(r["cycle"]) for r in rows]
    assert cycles == mcap_cycles, "CSV and MCAP hold different samples"
    # Every arm's tip force: the same numbers in both files.
    for row, arms in zip(rows, mcap_arms):
        for k, arm in enumerate(arms):
            csv_force = [float(row[f"arm{k}_tip_force_{c}_n"]) for c in "xyz"]
            assert csv_force == arm["force_base_n"], (row["cycle"], csv_force, arm)
            assert int(float(row[f"arm{k}_tip_valid"])) & 1 == int(arm["force_valid"])
    t = [float(r["t_s"]) for r in rows]
    assert t[0] == 0.0 and all(b >= a for a, b in zip(t, t[1:])), "t_s not monotonic"
    arm_count = max((len(a) for a in mcap_arms), default=0)
    print(f"csv ok: {len(rows)} rows, {len(first)} columns, {arm_count} arms, {t[-1]:.3f} s")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("mcap")
    ap.add_argument("csv")
    ap.add_argument("--estimates", type=int, default=None)
    a = ap.parse_args()
    try:
        cycles, arms = check_mcap(a.mcap, a.estimates)
        check_csv(a.csv, cycles, arms)
    except AssertionError as e:
        print(f"FAILED: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
