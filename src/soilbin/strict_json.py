"""Strict JSON: non-finite numbers written as ``null``, never as a bare ``NaN``.

Python's ``json`` writes ``NaN`` and ``Infinity``, which strict parsers (JavaScript,
jq, many JSON libraries) reject. Every JSON file or output soilbin writes from results
that may hold NaN (an empty target set's ranges, a ratio of missing values) goes through
:func:`finite_json` or :func:`json_text`.
"""

from __future__ import annotations

import json
import math


def finite_json(value):
    """``value`` with every non-finite float (NaN, ±inf) replaced by None, recursively.

    Dicts (keys as strings), lists and tuples are rebuilt; numpy scalars and arrays become
    Python numbers and lists (through ``tolist()``), so the result is plain JSON data.
    """
    if isinstance(value, dict):
        return {str(k): finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return finite_json(value.tolist())  # numpy array or scalar
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_text(value, **kwargs) -> str:
    """Strict JSON text of ``value`` (non-finite numbers as null, see :func:`finite_json`).

    ``allow_nan=False``: a NaN that slips past the sanitising raises instead of writing
    the bare ``NaN`` that strict parsers reject.
    """
    return json.dumps(finite_json(value), allow_nan=False, **kwargs)
