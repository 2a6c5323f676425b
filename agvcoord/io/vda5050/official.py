"""The official VDA 5050 JSON schemas shipped with agvcoord (``schemas/``, MIT, by the VDA).

A schema is named by the version it belongs to (``2.1.0``, ``3.0.0``) and the message it
describes (``order``, ``instantActions``, ``state``, ...), or given as a file of one's own.
The 3.0.0 schemas come from the standard's main branch: its 3.0.0 tag ships invalid JSON
(``schemas/SOURCES.md``).
"""

from __future__ import annotations

import re
from pathlib import Path

from agvcoord.errors import AgvcoordError

#: The folder of the shipped schemas, one subfolder per version.
SCHEMAS = Path(__file__).parent / "schemas"
#: The versions whose schemas are shipped.
VERSIONS = ("2.1.0", "3.0.0")


def shipped_schema(version: str, message: str) -> Path:
    """The shipped schema file of ``message`` in VDA 5050 ``version``.

    Raises
    ------
    AgvcoordError
        For a version or message that is not shipped, naming the ones that are.
    """
    if version not in VERSIONS:
        raise AgvcoordError(
            f"no VDA 5050 schemas of version {version!r} are shipped; choose "
            f"{' or '.join(VERSIONS)}, or give a schema file"
        )
    path = SCHEMAS / version / f"{message}.schema"
    if not path.is_file():
        names = sorted(p.stem for p in (SCHEMAS / version).glob("*.schema"))
        raise AgvcoordError(
            f"VDA 5050 {version} has no {message!r} schema; it has {', '.join(names)}"
        )
    return path


def schema_file(value: str, message: str) -> Path:
    """The schema a ``--schema`` value names: a shipped version's ``message`` schema where
    ``value`` is one of :data:`VERSIONS`, else the file at ``value``.

    Raises
    ------
    AgvcoordError
        For a value that reads as a version (``2.0.0``) of which no schemas are shipped and
        that is no file either.
    """
    if value in VERSIONS or (re.fullmatch(r"\d+\.\d+\.\d+", value) and not Path(value).exists()):
        return shipped_schema(value, message)
    return Path(value)
