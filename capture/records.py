"""Reading the JSON records that cross stage boundaries: one place for the one-line errors about them."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


MAX_RECORD_BYTES = 64 << 20  # a record (session.json, rig.json, a shard manifest) is kB to a few MB


def read_json(path: Path, error: type[Exception] = ValueError, missing: str = "missing") -> Any:
    """The parsed JSON of a record; `error` naming the file when it is absent, over MAX_RECORD_BYTES, not UTF-8 or not JSON."""
    try:
        with open(path, "rb") as fh:
            if os.fstat(fh.fileno()).st_size > MAX_RECORD_BYTES:  # refused from its size, before it is read
                raise error(f"{path}: larger than {MAX_RECORD_BYTES >> 20} MiB: not a record a2f writes")
            data = fh.read(MAX_RECORD_BYTES + 1)
        if len(data) > MAX_RECORD_BYTES:
            raise error(f"{path}: larger than {MAX_RECORD_BYTES >> 20} MiB: not a record a2f writes")
        return json.loads(data.decode("utf-8"))
    except FileNotFoundError:
        raise error(f"{path}: {missing}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise error(f"{path}: not valid JSON ({exc})") from None
