"""`agvcoord import` and `export`: layouts of other tools in, schedules out to AGVs."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from agvcoord import __version__
from agvcoord.cli.app import add_group, app, handle_errors, say
from agvcoord.cli.options import DEFAULT_VDA_VERSION, LayoutFormat, QuietOpt, VdaVersion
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
    check_outputs({"roadmap (--output)": output, "tasks (--tasks)": tasks}, {"layout": source})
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
    write_roadmap(result.roadmap, output, header)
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
            }
        )
    )


export_app = add_group(
    "export", "Export schedules to the formats AGVs and their master controls speak."
)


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
        VdaVersion, typer.Option(help="VDA 5050 version of the orders.")
    ] = DEFAULT_VDA_VERSION,
    manufacturer: Annotated[str, typer.Option(help="Header manufacturer.")] = "agvcoord",
    serial_prefix: Annotated[
        str, typer.Option("--serial-prefix", help="Prefix of each AGV's serialNumber.")
    ] = "",
    map_id: Annotated[str, typer.Option("--map-id", help="mapId of the node positions.")] = "map",
    roadmap: Annotated[
        Path | None, typer.Option("--roadmap", "-r", help="Roadmap, instead of the snapshot's.")
    ] = None,
) -> None:
    """One VDA 5050 order per AGV as JSON lines on stdout: its nodes and edges, each edge's maximum speed the solver's choice.

    The result is verified first; a result that fails verification, or an infeasible one, is not exported (exit 1).
    """
    from agvcoord.io.files import read_result
    from agvcoord.io.vda5050 import orders_from_result, orders_to_jsonl

    job = open_job(snapshot, roadmap, None, True)
    parsed = read_result(result)
    orders = orders_from_result(
        job.snapshot,
        parsed,
        version=version.value,
        manufacturer=manufacturer,
        serial_prefix=serial_prefix,
        map_id=map_id,
    )
    sys.stdout.write(orders_to_jsonl(orders))
    say(f"exported {len(orders)} VDA 5050 {version.value} orders")
