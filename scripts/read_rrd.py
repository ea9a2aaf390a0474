#!/usr/bin/env python3
"""Reads a relaynet .rrd recording with the rerun-sdk package and prints a JSON summary.

    .venv-rerun/bin/python scripts/read_rrd.py RECORDING.rrd [--rows ENTITY ...]

Output (one JSON object on stdout):
  version      rerun-sdk version that read the file
  recordings   number of recording stores; blueprints: number of blueprint stores
  entities     {path: {rows, static_rows, timelines, components}} for every entity of the
               first recording (rows = temporal rows; rerun's own `__properties` included)
  digest       SHA-256 of the recording's content: every row of every entity (row ids
               wall-clock `log_time` and `__properties` left out, since they differ
               between runs), sorted, so
               two recordings of the same mission have the same digest however the SDK
               cut them into chunks
  rows         with --rows ENTITY: that entity's temporal rows (static ones with
               --static) as lists of {column: value}, sorted by the `step` timeline then
               by content

Set up the package with scripts/ci-setup.sh.
"""

import argparse
import hashlib
import json
import sys

from rerun.experimental import RrdReader
import pyarrow as pa
import rerun


def canonical(value):
    """JSON-able, deterministic form of an Arrow value converted by to_pylist()."""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (bytes, bytearray)):
        return hashlib.sha256(value).hexdigest()
    if isinstance(value, dict):
        return {k: canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    if hasattr(value, "isoformat"):
        return str(value)
    if hasattr(value, "total_seconds"):
        return repr(value.total_seconds())
    return value


def to_pylist(column):
    """Values of one Arrow column; times as integer ticks (exact, and never out of the
    range of Python's datetime)."""
    if pa.types.is_timestamp(column.type) or pa.types.is_duration(column.type):
        column = column.cast(pa.int64())
    return column.to_pylist()


def is_row_id(name):
    return "RowId" in name or name.endswith("row_id")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rrd")
    parser.add_argument("--rows", action="append", default=[], metavar="ENTITY")
    parser.add_argument(
        "--static", action="store_true", help="with --rows: the static rows instead"
    )
    args = parser.parse_args()

    reader = RrdReader(args.rrd)
    entities = {}
    rows_by_entity = {}
    for chunk in reader.stream():
        path = chunk.entity_path
        info = entities.setdefault(
            path, {"rows": 0, "static_rows": 0, "timelines": set(), "components": set()}
        )
        if chunk.is_static:
            info["static_rows"] += chunk.num_rows
        else:
            info["rows"] += chunk.num_rows
        info["timelines"].update(chunk.timeline_names)
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if not is_row_id(n)]
        info["components"].update(n for n in names if n not in chunk.timeline_names)
        if path.startswith("/__"):
            continue
        # `log_time` is the wall clock at logging: not content.
        names = [n for n in names if n != "log_time"]
        columns = {n: to_pylist(batch.column(n)) for n in names}
        out = rows_by_entity.setdefault(path, [])
        for r in range(batch.num_rows):
            row = {n: canonical(columns[n][r]) for n in names if columns[n][r] is not None}
            row["static"] = chunk.is_static
            out.append(row)

    digest = hashlib.sha256()
    for path in sorted(rows_by_entity):
        lines = sorted(json.dumps(row, sort_keys=True) for row in rows_by_entity[path])
        digest.update(path.encode())
        for line in lines:
            digest.update(line.encode())

    summary = {
        "version": rerun.__version__,
        "recordings": len(reader.recordings()),
        "blueprints": len(reader.blueprints()),
        "entities": {
            p: {
                "rows": i["rows"],
                "static_rows": i["static_rows"],
                "timelines": sorted(i["timelines"]),
                "components": sorted(i["components"]),
            }
            for p, i in sorted(entities.items())
        },
        "digest": digest.hexdigest(),
    }
    if args.rows:
        selected = {}
        for p in args.rows:
            key = p if p.startswith("/") else "/" + p
            rows = [r for r in rows_by_entity.get(key, []) if r["static"] == args.static]
            rows.sort(key=lambda r: (r.get("step", -1), json.dumps(r, sort_keys=True)))
            selected[key] = rows
        summary["rows"] = selected
    json.dump(summary, sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
