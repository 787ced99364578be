"""Small file helpers shared by the commands, the experiment layer and the developer tools.

- ``json_safe``: a JSON-ready copy of a record (non-finite floats as "inf"/"-inf"/"nan",
  which the parameter models read back; NumPy values as Python ones);
- ``write_text_atomic``: write a text file through a temporary file and a rename, so that a
  reader never sees half a file;
- ``default_file_mode``: the mode ``open`` would give a new file under the current umask;
- ``to_toml``: TOML text of nested dicts of scalars (the configuration files ``--config``
  reads; ``aidm config show``, ``aidm fit``'s ``best.toml``).
"""

from __future__ import annotations

import json
import math
import os
import re
import uuid
from pathlib import Path
from typing import Any, Mapping

from aidm._model import json_safe

__all__ = ["default_file_mode", "json_safe", "to_toml", "write_text_atomic"]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")  # TOML bare keys (as aidm.config.BARE_KEY)


def default_file_mode() -> int:
    """rw for whoever the umask allows (what ``open`` would give a new file)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` (creating its folder) through a temporary file beside it and
    a rename; nothing is left behind on failure."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".tmp-{uuid.uuid4().hex}{path.suffix}"
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def to_toml(data: Mapping[str, Any]) -> str:
    """TOML text of nested dicts of scalars (scalars first, then one table per sub-dict).

    >>> print(to_toml({"preset": "published", "driver": {"planner": {"n_policies": 10}}}), end="")
    preset = "published"
    <BLANKLINE>
    [driver.planner]
    n_policies = 10
    """
    lines: list[str] = []

    def emit(table: Mapping[str, Any], prefix: tuple[str, ...]) -> None:
        scalars = {k: v for k, v in table.items() if not isinstance(v, Mapping)}
        subtables = {k: v for k, v in table.items() if isinstance(v, Mapping)}
        if prefix and (scalars or not subtables):
            lines.append("")
            lines.append("[" + ".".join(_toml_key(p) for p in prefix) + "]")
        lines.extend(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in scalars.items())
        for k, v in subtables.items():
            emit(v, prefix + (k,))

    emit(data, ())
    return "\n".join(lines).lstrip("\n") + "\n"
