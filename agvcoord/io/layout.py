"""Layouts of other tools as agvcoord roadmaps: import one, write the roadmap document.

:func:`import_layout` reads a layout with the importer of its format; :func:`roadmap_text` is
the pure serialisation of a roadmap document (YAML or JSON), and :func:`write_roadmap` the
thin writer over it, which refuses a roadmap too large to be read back.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from agvcoord.errors import InputError, Problem
from agvcoord.io import disk
from agvcoord.io.formats import LAYOUT_FORMATS
from agvcoord.io.importers import ImportResult
from agvcoord.model.roadmap import Roadmap, Sector


def import_layout(
    fmt: str,
    source: Path,
    *,
    diameter: float | None = None,
    v_min: float | None = None,
    v_max: float | None = None,
    layout: str | None = None,
    vehicle_type: str | None = None,
    cell: float = 1.0,
    aisle_width: int = 2,
    split: bool = True,
    sectors_from_blocks: bool = False,
) -> ImportResult:
    """Read the layout ``source`` of format ``fmt`` (one of :data:`LAYOUT_FORMATS`).

    ``layout`` and ``vehicle_type`` are LIF's, ``cell`` [m] and ``aisle_width`` [cells]
    MovingAI's; ``diameter`` [m],
    ``v_min`` and ``v_max`` [m/s] override the vehicle the layout gives, for every format.
    With ``split``, segments are cut where an intersection area's border falls inside them
    (:func:`agvcoord.geometry.refine.refine`), so that sectors can follow the junctions; the
    result's ``pieces`` say which. With ``sectors_from_blocks`` (openTCS), the plant's blocks
    become given sectors and the segments they leave out get sectors of their own
    (:func:`agvcoord.geometry.sectors.partition_around`); they are checked as precompute
    checks given sectors. The roadmap document is validated as agvcoord reads roadmaps.

    Raises
    ------
    agvcoord.errors.InputError
        When the layout cannot be read or is invalid.
    """
    if fmt not in LAYOUT_FORMATS:
        raise ValueError(f"fmt must be one of {', '.join(LAYOUT_FORMATS)}, not {fmt!r}")
    common: dict[str, Any] = {"diameter": diameter, "v_min": v_min, "v_max": v_max}
    if fmt == "opentcs":
        from agvcoord.io.importers.opentcs import import_opentcs

        result = import_opentcs(source, **common)
    elif fmt == "lif":
        from agvcoord.io.importers.lif import import_lif

        result = import_lif(source, layout=layout, vehicle_type=vehicle_type, **common)
    else:
        from agvcoord.io.importers.movingai import import_movingai

        result = import_movingai(source, cell=cell, aisle_width=aisle_width, **common)
    from agvcoord.model.document import Document
    from agvcoord.model.roadmap import load_roadmap

    roadmap = load_roadmap(Document(result.roadmap, str(source)))  # a bug if it fails
    if split:
        from agvcoord.geometry.refine import refine

        refinement = refine(result.roadmap, roadmap)
        if refinement.pieces:
            result.roadmap = refinement.document
            result.pieces = refinement.pieces
            roadmap = load_roadmap(Document(result.roadmap, str(source)))
    if sectors_from_blocks:
        result.roadmap["sectors"] = _block_sectors(result, roadmap, str(source))
        load_roadmap(Document(result.roadmap, str(source)))
    return result


def _block_sectors(result: ImportResult, roadmap: Roadmap, source: str) -> list[dict[str, Any]]:
    """The plant's blocks as sectors (through the pieces of split paths), the rest computed;
    raise :class:`InputError` when they break the rules of sectors."""
    from agvcoord.geometry.collision import collision_pairs
    from agvcoord.geometry.sectors import check_sectors, intersection_areas, partition_around

    if not result.blocks:
        raise InputError(
            [Problem(source, "", "--sectors-from-blocks: the plant has no block holding a path")]
        )
    given = [
        Sector(name, tuple(p for sid in members for p in result.pieces.get(sid, [sid])))
        for name, members in result.blocks.items()
    ]
    areas = intersection_areas(roadmap, collision_pairs(roadmap))
    sectors = partition_around(roadmap, areas, given)
    violations = check_sectors(roadmap, sectors, areas)
    if violations:
        raise InputError(
            [
                Problem(source, f"block {v.sector!r}" if v.sector else "blocks", v.message)
                for v in violations
            ]
            + [
                Problem(
                    source,
                    "",
                    "the plant's blocks cannot be sectors as they are; import without "
                    "--sectors-from-blocks to have the sectors computed",
                )
            ]
        )
    return [{"id": sec.id, "segments": list(sec.segments)} for sec in sectors]


def roadmap_text(roadmap: dict[str, Any], fmt: str = "yaml", header: str = "") -> str:
    """The roadmap document as the text of a roadmap file: ``"json"`` on one line, or YAML.

    ``header`` (comment lines, each starting with ``#``) opens a YAML file; JSON has none.
    """
    if fmt == "json":
        return json.dumps(roadmap, separators=(",", ":")) + "\n"
    import yaml

    # libyaml's emitter when there is one: PyYAML's own takes 20 s on a 130,000-segment
    # grid; the text is the same.
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    return header + yaml.dump(
        roadmap, Dumper=dumper, sort_keys=False, default_flow_style=None, width=100
    )


def write_roadmap(roadmap: dict[str, Any], path: str | Path, header: str = "") -> None:
    """Write the roadmap document to ``path``: JSON for a ``.json`` name, else YAML.

    Raises
    ------
    agvcoord.errors.InputError
        When the file would be larger than agvcoord reads back; nothing is written.
    agvcoord.errors.AgvcoordError
        When the file cannot be written.
    """
    fmt = "json" if Path(path).suffix.lower() == ".json" else "yaml"
    text = roadmap_text(roadmap, fmt, header)
    size = len(text.encode("utf-8"))
    if size > disk.MAX_DOCUMENT_BYTES:
        # A roadmap that precompute would refuse to read is no use to write.
        raise InputError(
            [
                Problem(
                    str(path),
                    "",
                    f"the roadmap would be {size:,} bytes ({len(roadmap['segments']):,} "
                    f"segments), over the {disk.MAX_DOCUMENT_BYTES:,} bytes agvcoord reads "
                    "back; nothing was written. Import a part of the layout (crop the map) instead",
                )
            ]
        )
    disk.write_atomic(path, text)
