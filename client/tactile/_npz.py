"""Reading the `.npz` archives of recordings and models: all arrays at once, no pickles."""

from __future__ import annotations

import io
import json
import zipfile
import zlib
from typing import Any

import numpy as np


class NpzError(ValueError):
    """The bytes are not a readable `.npz` archive of plain arrays with a JSON `meta` record."""


def read(data: bytes) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The archive's `meta` JSON object and its other arrays."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise NpzError(f"not a readable .npz archive: {exc}") from None
    if "meta" not in arrays:
        raise NpzError("the archive lacks its meta record")
    try:
        meta = json.loads(arrays.pop("meta").tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise NpzError(f"the meta record is not JSON: {exc}") from None
    if not isinstance(meta, dict):
        raise NpzError("the meta record is not a JSON object")
    return meta, arrays
