"""`agvcoord import` and `export`: layouts of other tools in, schedules out to AGVs."""

from __future__ import annotations

import json
import os
import sys
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, TypeAlias

import typer

from agvcoord import __version__
from agvcoord.cli.app import add_group, app, handle_errors, say
from agvcoord.cli.options import (
    DEFAULT_VDA_VERSION,
    LayoutFormat,
    QuietOpt,
    VdaVersion,
    choices,
)
from agvcoord.cli.solve import open_job
from agvcoord.errors import AgvcoordError


@app.command("import")
@handle_errors
def import_layout(
    fmt: Annotated[
        LayoutFormat,
        typer.Argument(
            help="opentcs (plant model XML), lif (VDMA LIF 1.0 JSON) or movingai (grid map).",
            metavar="FORMAT",
        ),
    ],
    source: Annotated[
        Path, typer.Argument(help="The layout file.", show_default=False, metavar="SOURCE")
    ],
    output: Annotated[
        Path, typer.Option("--output", "-o", help="Roadmap to write (.yaml or .json).")
    ],
    diameter: Annotated[
        float | None, typer.Option(min=0.0, help="Vehicle disc diameter delta \\[m].")
    ] = None,
    v_min: Annotated[
        float | None, typer.Option("--v-min", min=0.0, help="Default lower speed bound \\[m/s].")
    ] = None,
    v_max: Annotated[
        float | None, typer.Option("--v-max", min=0.0, help="Default upper speed bound \\[m/s].")
    ] = None,
    layout: Annotated[
        str | None, typer.Option(help="lif: the layout to import when there are several.")
    ] = None,
    vehicle_type: Annotated[
        str | None,
        typer.Option(
            "--vehicle-type", help="lif: the vehicle type whose edges and speeds to take."
        ),
    ] = None,
    cell: Annotated[
        float, typer.Option(min=0.0, help="movingai: size of a grid cell \\[m].")
    ] = 1.0,
    aisle_width: Annotated[
        int,
        typer.Option(
            "--aisle-width",
            min=1,
            help="movingai: corridors up to this many cells wide become parallel lanes, "
            "with no link across them (1 keeps every link).",
        ),
    ] = 2,
    split: Annotated[
        bool,
        typer.Option(
            "--split/--no-split",
            help=(
                "Cut segments where an intersection area's border falls inside them (pieces "
                "S#1, S#2, ... with `part_of`), so that sectors follow the junctions; "
                "--no-split keeps the layout's segments whole."
            ),
        ),
    ] = True,
    sectors_from_blocks: Annotated[
        bool,
        typer.Option(
            "--sectors-from-blocks",
            help=(
                "opentcs: the plant's blocks become sectors (the rest computed around them), "
                "checked as precompute checks given sectors."
            ),
        ),
    ] = False,
    tasks: Annotated[
        Path | None,
        typer.Option(
            help="opentcs: also write a tasks file for simulate (.yaml or .json): the plant's "
            "locations as stations, an AGV per vehicle."
        ),
    ] = None,
    fleet: Annotated[
        Path | None,
        typer.Option(
            help="opentcs: also write a fleet file for `export vda5050 --fleet` (.yaml or "
            ".json) from the vehicles' vda5050:* properties."
        ),
    ] = None,
    quiet: QuietOpt = False,
) -> None:
    """Import a layout from openTCS, VDMA LIF or a MovingAI grid map as an agvcoord roadmap.

    Reports on stderr what was read, skipped and warned about, and a JSON summary on stdout. The roadmap is validated before it is written.
    """
    from agvcoord.io.disk import check_outputs
    from agvcoord.io.layout import import_layout as read_layout
    from agvcoord.io.layout import write_roadmap

    if sectors_from_blocks and fmt.value != "opentcs":
        raise AgvcoordError(
            f"--sectors-from-blocks is for openTCS plants, whose blocks it reads; a {fmt.value} "
            "layout has none"
        )
    if tasks is not None and fmt.value != "opentcs":
        raise AgvcoordError(
            f"--tasks is for openTCS plants, whose locations make the stations; a {fmt.value} "
            "layout names none: write the tasks file by hand (`agvcoord schema tasks`)"
        )
    if fleet is not None and fmt.value != "opentcs":
        raise AgvcoordError(
            f"--fleet is for openTCS plants, whose vehicles' vda5050:* properties make it; a "
            f"{fmt.value} layout names none: write the fleet file by hand (`agvcoord schema fleet`)"
        )
    check_outputs(
        {"roadmap (--output)": output, "tasks (--tasks)": tasks, "fleet (--fleet)": fleet},
        {"layout": source},
    )
    result = read_layout(
        fmt.value,
        source,
        diameter=diameter,
        v_min=v_min,
        v_max=v_max,
        layout=layout,
        vehicle_type=vehicle_type,
        cell=cell,
        aisle_width=aisle_width,
        split=split,
        sectors_from_blocks=sectors_from_blocks,
    )
    header = f"# Imported by agvcoord {__version__} from {source} ({fmt.value}).\n"
    plan = None
    if tasks is not None:
        from agvcoord.io.importers.tasks import plant_tasks, write_tasks

        roadmap_name = os.path.relpath(output.absolute(), tasks.absolute().parent)
        plan = plant_tasks(result, Path(roadmap_name).as_posix(), str(tasks))
    crew = None
    if fleet is not None:
        from agvcoord.io.importers.fleet import plant_fleet

        crew = plant_fleet(result, str(source))
    write_roadmap(result.roadmap, output, header)
    if crew is not None and fleet is not None:
        from agvcoord.io.importers.tasks import write_tasks

        write_tasks(crew.document, fleet, header)
    if plan is not None and tasks is not None:
        usage = (
            "# `agvcoord simulate ROADMAP THIS --random-tasks N` draws tasks between stations.\n"
        )
        write_tasks(plan.document, tasks, header + usage)
    if not quiet:
        read = ", ".join(f"{n} {what}" for what, n in result.read.items())
        say(f"import {fmt.value}: read {read}")
        for what, n in result.skipped.items():
            say(f"  skipped {n} {what}")
        for warning in result.warnings[:20]:
            say(f"warning: {warning}")
        if len(result.warnings) > 20:
            say(f"warning: ... and {len(result.warnings) - 20} more")
        if result.pieces:
            count = sum(len(p) for p in result.pieces.values())
            say(
                f"split {len(result.pieces)} segments into {count} pieces at "
                "intersection-area borders (--no-split keeps them whole)"
            )
        say(
            f"wrote {output}: {len(result.roadmap['nodes'])} nodes, {len(result.roadmap['segments'])} segments"
        )
        if plan is not None:
            for warning in plan.warnings:
                say(f"warning: {warning}")
            doc = plan.document
            say(f"wrote {tasks}: {len(doc['stations'])} stations, {len(doc['agvs'])} AGVs")
        if crew is not None:
            for warning in crew.warnings:
                say(f"warning: {warning}")
            say(f"wrote {fleet}: {len(crew.document['vehicles'])} VDA 5050 vehicles")
    print(
        json.dumps(
            {
                "format": fmt.value,
                "source": str(source),
                "roadmap": str(output),
                "read": result.read,
                "skipped": result.skipped,
                "warnings": len(result.warnings),
                "nodes": len(result.roadmap["nodes"]),
                "segments": len(result.roadmap["segments"]),
                "split": len(result.pieces),
                "blocks": len(result.blocks),
                "stations": len(result.stations),
                **({"tasks": str(tasks)} if tasks is not None else {}),
                **({"fleet": str(fleet)} if fleet is not None else {}),
            }
        )
    )


export_app = add_group(
    "export", "Export schedules to the formats AGVs and their master controls speak."
)


if TYPE_CHECKING:
    VdaRelease: TypeAlias = Enum
else:
    VdaRelease = choices("VdaRelease", ("all", "zones"))
DEFAULT_RELEASE = VdaRelease("all")


@export_app.command("vda5050")
@handle_errors
def export_vda5050(
    snapshot: Annotated[
        str,
        typer.Argument(help="Snapshot the result answers.", show_default=False, metavar="SNAPSHOT"),
    ],
    result: Annotated[
        str,
        typer.Argument(help="Result of `agvcoord solve`.", show_default=False, metavar="RESULT"),
    ],
    version: Annotated[
        VdaVersion, typer.Option(help="VDA 5050 version of AGVs without a fleet entry.")
    ] = DEFAULT_VDA_VERSION,
    manufacturer: Annotated[
        str | None,
        typer.Option(help="Header manufacturer of AGVs without a fleet entry (default agvcoord)."),
    ] = None,
    serial_prefix: Annotated[
        str | None,
        typer.Option(
            "--serial-prefix",
            help="serialNumber of an AGV without a fleet entry: this prefix + its id.",
        ),
    ] = None,
    map_id: Annotated[
        str, typer.Option("--map-id", help="mapId of AGVs without a fleet entry.")
    ] = "map",
    fleet: Annotated[
        Path | None,
        typer.Option(
            help="Fleet file (YAML or JSON, `agvcoord schema fleet`): each AGV id's "
            "manufacturer, serial_number, version, map_id and interface."
        ),
    ] = None,
    session: Annotated[
        Path | None,
        typer.Option(
            help="Folder of the session: header ids and running orders continue across "
            "exports (vda5050-session.json in it, made when missing)."
        ),
    ] = None,
    release: Annotated[
        VdaRelease,
        typer.Option(
            help="all: each whole path released, one order per AGV; zones: up to the next "
            "conflict zone the AGV does not own yet, the rest as horizon, and a timeline "
            "of the updates that extend it (results with waits need zones)."
        ),
    ] = DEFAULT_RELEASE,
    merge_pieces: Annotated[
        bool,
        typer.Option(
            "--merge-pieces",
            help="The pieces of a split layout segment become one edge with its id (for a "
            "vehicle map with only the plant's points), at the lowest speed of its pieces.",
        ),
    ] = False,
    roadmap: Annotated[
        Path | None, typer.Option("--roadmap", "-r", help="Roadmap, instead of the snapshot's.")
    ] = None,
) -> None:
    """VDA 5050 orders as a master control sends them, as JSON lines on stdout.

    With --release all, one order per AGV; with --release zones, a timeline: one line `{"at": s, "topic": ..., "message": order}` per order and update, `at` seconds after the start. The result is verified first; a result that fails verification, or an infeasible one, is not exported (exit 1).
    """
    from agvcoord.io.files import read_result
    from agvcoord.io.vda5050.fleet import FleetDefault, fleet_vehicles, read_fleet
    from agvcoord.io.vda5050.orders import orders_to_jsonl
    from agvcoord.io.vda5050.release import export_vda5050 as export
    from agvcoord.io.vda5050.session import read_session, write_session

    job = open_job(snapshot, roadmap, None, True)
    parsed = read_result(result)
    plan = read_fleet(fleet) if fleet is not None else None
    default = None
    if plan is None or manufacturer is not None or serial_prefix is not None:
        default = FleetDefault(
            manufacturer if manufacturer is not None else "agvcoord",
            serial_prefix or "",
            version.value,
            map_id,
        )
    vehicles = fleet_vehicles([s.id for s in parsed.vehicles], plan, default)
    state = read_session(session) if session is not None else None
    out = export(
        job.snapshot,
        parsed,
        vehicles,
        release=release.value,
        session=state,
        merge_pieces=merge_pieces,
    )
    # The session first: a session folder that cannot be written stops the export before a
    # line is out, rather than after a timeline the session does not know of.
    if session is not None:
        write_session(session, out.session)
    sys.stdout.write(orders_to_jsonl(out.orders if release.value == "all" else out.lines))
    sys.stdout.flush()
    updates = len(out.orders) - len(parsed.vehicles)
    pauses = f", {out.pauses} instant actions (pauses)" if out.pauses else ""
    say(
        f"exported {len(parsed.vehicles)} VDA 5050 orders"
        + (f" and {updates} order updates{pauses} (a timeline)" if release.value == "zones" else "")
        + (f"; session kept in {session}" if session is not None else "")
    )
