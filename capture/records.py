"""Reading the JSON records that cross stage boundaries: one place for the one-line errors about them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dag.errors import InputError
from dag.yamlio import read_bounded


MAX_RECORD_BYTES = 64 << 20  # a record (session.json, rig.json, a shard manifest) is kB to a few MB


def read_json(path: Path, error: type[Exception] = ValueError, missing: str = "missing") -> Any:
    """The parsed JSON of a record; `error` naming the file when it is absent, over MAX_RECORD_BYTES, not UTF-8 or not JSON."""
    try:
        data = read_bounded(path, str(path), MAX_RECORD_BYTES)  # a regular file only: a FIFO is never waited on
        return json.loads(data.decode("utf-8"))
    except FileNotFoundError:
        raise error(f"{path}: {missing}") from None
    except InputError as exc:
        raise error(f"{exc}: not a record a2f writes") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise error(f"{path}: not valid JSON ({exc})") from None
    except RecursionError:
        raise error(f"{path}: not valid JSON (nested too deeply)") from None
