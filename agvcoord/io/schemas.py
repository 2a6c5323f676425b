"""JSON Schemas of the file formats, generated from the pydantic models that read them."""

from __future__ import annotations

import json
from typing import Any

from agvcoord.model.formats import MODELS

DESCRIPTIONS = {
    "roadmap": "agvcoord roadmap: nodes, directed segments, the vehicle disc, optional sectors.",
    "sectors": "agvcoord sectors file: the sector partition of a roadmap, given on its own.",
    "snapshot": "agvcoord snapshot: the AGVs of one sector at time 0.",
    "result": "agvcoord result of `solve`: speeds and times per AGV and segment, zone orders.",
    "stream-line": "agvcoord output line of `stream`: a result with its input line and exit code, or the errors of a bad line.",
    "stream-snapshot": "agvcoord input line of `stream`: a snapshot whose roadmap may be left out (the served one), with an optional id for correlation.",
    "fleet": "agvcoord fleet file of `export vda5050 --fleet`: each AGV id's VDA 5050 manufacturer, serial number, version, map and topic prefix.",
    "tasks": "agvcoord tasks file of `simulate`: AGVs with start nodes, pick-and-drop tasks, stations.",
}


def schema(name: str) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of one file format."""
    doc = MODELS[name].model_json_schema()
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"agvcoord/{name}.schema.json",
        **doc,
        "description": DESCRIPTIONS[name],
    }


def schema_text(name: str) -> str:
    return json.dumps(schema(name), indent=2, sort_keys=False) + "\n"


def schema_filename(name: str) -> str:
    return f"{name}.schema.json"
