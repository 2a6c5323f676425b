"""`agvcoord snapshot`: a snapshot of a fleet, from routes or from VDA 5050 states."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from typer.core import TyperCommand

from agvcoord.cli.app import app, handle_errors, say
from agvcoord.cli.options import QuietOpt
from agvcoord.errors import AgvcoordError

#: Joins the three values of one ``--agv`` into the one value the option parser reads.
_JOIN = "\x1f"

#: A word that is an option, not a value: ``--x`` or ``-o``, but not ``-3.5,2``.
_OPTION = re.compile(r"--|-[^\d.]")


class _AgvTriples(TyperCommand):
    """A command whose ``--agv`` takes three values, ``ID FROM TO``, and may be repeated.

    typer has no repeated option of several values; the three words after each ``--agv`` are
    joined into one before parsing and split again by the command. A value may start with a
    dash and a number (``-3.5,2``); ``--agv V1 -o x`` lacks its values.
    """

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        out: list[str] = []
        i = 0
        while i < len(args):
            word = args[i]
            if word == "--":
                out += args[i:]
                break
            if word == "--agv":
                values = args[i + 1 : i + 4]
                if len(values) < 3 or any(_OPTION.match(v) for v in values):
                    raise typer.BadParameter(
                        "needs three values: ID FROM TO", ctx=ctx, param_hint="'--agv'"
                    )
                out += [word, _JOIN.join(values)]
                i += 4
                continue
            out.append(word)
            i += 1
        return super().parse_args(ctx, out)


@app.command(cls=_AgvTriples)
@handle_errors
def snapshot(
    roadmap: Annotated[
        Path, typer.Argument(help="Roadmap file.", show_default=False, metavar="ROADMAP")
    ],
    agv: Annotated[
        list[str] | None,
        typer.Option(
            "--agv",
            metavar="ID FROM TO",
            help="An AGV and its route, one option per AGV: FROM is a node id, SEGMENT@OFFSET "
            "(metres along the segment) or X,Y (snapped to the nearest segment); TO a node id. "
            "The route is a shortest path.",
            show_default=False,
        ),
    ] = None,
    vda5050: Annotated[
        Path | None,
        typer.Option(
            "--vda5050",
            metavar="STATES",
            help="VDA 5050 state messages (2.x or 3.0; JSON lines, or one JSON message or "
            "list): each vehicle's position and the edges its order still drives.",
        ),
    ] = None,
    schema: Annotated[
        str | None,
        typer.Option(
            "--schema",
            metavar="VERSION|FILE",
            help="With --vda5050: validate every message against the official state schema "
            "of VDA 5050 2.1.0 or 3.0.0 (shipped with agvcoord), or against a state.schema "
            "file (write ./2.1.0 for a file of that name).",
        ),
    ] = None,
    output: Annotated[
        str, typer.Option("--output", "-o", help="Snapshot file; - is stdout.")
    ] = "-",
    per_sector: Annotated[
        bool,
        typer.Option(
            "--per-sector",
            help="Write one snapshot per sector as JSON lines (the input of `agvcoord "
            "stream`): the AGVs in it, each path up to where it leaves the sector.",
        ),
    ] = False,
    cache: Annotated[
        Path | None,
        typer.Option(
            "--cache",
            "-c",
            help="Cache from `precompute`, for the sectors. Without it, the cache beside the "
            "roadmap is used when current, else they are computed on the fly.",
        ),
    ] = None,
    snap_tolerance: Annotated[
        float | None,
        typer.Option(
            "--snap-tolerance",
            min=0.0,
            help="How far a position X,Y may be from the roadmap \\[m] (default delta/2).",
            show_default=False,
        ),
    ] = None,
    quiet: QuietOpt = False,
) -> None:
    """Write the snapshot of AGVs given by their routes (--agv) or by their VDA 5050 states (--vda5050).

    The snapshot is validated (as `solve` reads it: AGVs closer than delta are refused) before it is written. Reports on stderr each AGV's route length, segments and sector.
    """
    from agvcoord.io.disk import check_outputs, write_atomic
    from agvcoord.io.files import load_or_compute, read_roadmap
    from agvcoord.io.text import dumps_json
    from agvcoord.io.vda5050.official import schema_file
    from agvcoord.model.placement import (
        RouteRequest,
        checked_snapshot,
        place_orders,
        place_routes,
        sector_documents,
        snapshot_document,
    )

    if (agv is None) == (vda5050 is None):
        raise AgvcoordError(
            "give the AGVs either as --agv ID FROM TO (one option per AGV) or as --vda5050 "
            "STATES, one of the two"
        )
    if schema is not None and vda5050 is None:
        raise AgvcoordError("--schema validates the messages of --vda5050; give --vda5050 STATES")
    schema_path = None if schema is None else schema_file(schema, "state")
    check_outputs(
        {"snapshot (--output)": output},
        {
            "roadmap": roadmap,
            "states (--vda5050)": vda5050,
            "schema": schema_path,
            "cache": cache,
        },
    )
    rm = read_roadmap(roadmap)
    tolerance = rm.delta / 2 if snap_tolerance is None else snap_tolerance
    if agv is not None:
        requests = []
        for value in agv:
            agv_id, start, target = value.split(_JOIN)
            requests.append(RouteRequest(agv_id, start, target, source=f"--agv {agv_id}"))
        placements = place_routes(rm, requests, tolerance)
    else:
        from agvcoord.io.vda5050_state import read_states

        assert vda5050 is not None
        orders, notes = read_states(vda5050, schema_path)
        placements = place_orders(rm, orders, tolerance)
        placements.notes[:0] = notes
    if not placements.vehicles:
        for note in placements.notes:
            say(f"note: {note}")
        raise AgvcoordError(f"{vda5050}: no AGV has an order to drive; no snapshot to write")
    lookup = load_or_compute(rm, roadmap, cache)
    sector_ids = {s.id for s in lookup.pre.sectors}
    sector_of = lookup.pre.sector_of()
    source = "<snapshot>" if output == "-" else output
    if per_sector:
        docs = sector_documents(placements.vehicles, sector_of, str(roadmap))
        # The whole fleet first: AGVs of two sectors may overlap too.
        checked_snapshot(
            snapshot_document(placements.vehicles, str(roadmap)), rm, sector_ids, source
        )
        for doc in docs:
            checked_snapshot(doc, rm, sector_ids, source)
        import json

        text = "".join(json.dumps(doc, allow_nan=False) + "\n" for doc in docs)
    else:
        ref = (
            str(roadmap)
            if output == "-"
            else os.path.relpath(roadmap.absolute(), Path(output).absolute().parent)
        )
        doc = snapshot_document(placements.vehicles, Path(ref).as_posix())
        checked_snapshot(doc, rm, sector_ids, source)
        text = dumps_json(doc)
    if output == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        write_atomic(output, text)
    if quiet:
        return
    if lookup.note:
        say(lookup.note)
    for note in placements.notes:
        say(f"note: {note}")
    for v in placements.vehicles:
        if v.snap is not None:
            at = f" (node {v.snap.node!r})" if v.snap.node is not None else ""
            say(
                f"{v.id}: snapped {v.snap.distance:.3g} m onto segment {v.snap.segment!r} at "
                f"{v.snap.offset:.6g} m{at}"
            )
        sector = sector_of.get(v.path[0])
        say(
            f"{v.id}: {v.length(rm):.6g} m to drive on {len(v.path)} segment(s), in sector "
            f"{sector if sector is not None else '(none)'}"
        )
    where = f"{len(docs)} sector snapshot(s)" if per_sector else "a snapshot"
    say(
        f"wrote {where} of {len(placements.vehicles)} AGV(s) to {'stdout' if output == '-' else output}"
    )
