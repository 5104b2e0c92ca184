"""The per-episode records of a run folder, plain (``episodes.jsonl``) or compressed
(``episodes.jsonl.gz``, as committed under docs/evaluation_results/)."""

from __future__ import annotations

import gzip
import json
from pathlib import Path
from typing import Any

from shapegrasp_env.evaluation.runner import EPISODES_FILE, read_records

COMPRESSED_FILE = EPISODES_FILE + ".gz"


def load_run_records(run_dir: str | Path) -> list[dict[str, Any]]:
    """Every record of ``run_dir``, sorted by episode index; FileNotFoundError if it has none."""
    run_dir = Path(run_dir)
    plain, packed = run_dir / EPISODES_FILE, run_dir / COMPRESSED_FILE
    if plain.exists():
        records = read_records(plain)
    elif packed.exists():
        with gzip.open(packed, "rt") as f:
            records = [json.loads(line) for line in f if line.strip()]
    else:
        raise FileNotFoundError(f"{run_dir} has neither {EPISODES_FILE} nor {COMPRESSED_FILE}")
    return sorted(records, key=lambda r: r["index"])


def compress_records(run_dir: str | Path) -> Path:
    """Write ``episodes.jsonl.gz`` beside ``episodes.jsonl`` (deterministic bytes: no mtime)."""
    run_dir = Path(run_dir)
    records = load_run_records(run_dir)
    out = run_dir / COMPRESSED_FILE
    payload = "".join(json.dumps(r, sort_keys=True) + "\n" for r in records).encode()
    with open(out, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as f:
        f.write(payload)
    return out
