"""Read a catoa .rrd with the rerun-sdk Python reader (rerun.experimental.RrdReader) and print,
as JSON: every entity path with its row count and timelines, and node 0's true positions in
period order. Used by the Rust test `viz::recording_reads_back_with_rerun_s_own_reader`."""

import json
import sys

import rerun.experimental as rrx


def main(path: str) -> None:
    chunks = rrx.RrdReader(path).store().stream().to_chunks()
    entities: dict[str, dict] = {}
    truth: dict[int, list[float]] = {}
    for c in chunks:
        e = str(c.entity_path)
        info = entities.setdefault(e, {"rows": 0, "timelines": set(), "static": False})
        info["rows"] += c.num_rows
        info["timelines"].update(c.timeline_names)
        info["static"] = info["static"] or c.is_static
        if e == "/world/nodes/0/truth":
            b = c.to_record_batch()
            periods = b.column("period").to_pylist()
            positions = b.column("Points3D:positions").to_pylist()
            for p, pos in zip(periods, positions):
                truth[p] = pos[0]
    for info in entities.values():
        info["timelines"] = sorted(info["timelines"])
    json.dump({"entities": entities, "truth0": [truth[p] for p in sorted(truth)], "periods": sorted(truth)}, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
