"""The JSON Schemas in schemas/ are generated from the models, and the files obey them."""

from __future__ import annotations

import json

import jsonschema
import pytest
import yaml
from conftest import ROOT, SAMPLES, sample_snapshots

from agvcoord.io.files import read_job
from agvcoord.io.schemas import MODELS, schema, schema_filename
from agvcoord.model.result import result_to_dict
from agvcoord.solve.coordination import solve_snapshot

REGENERATE = "python -m agvcoord schema --write schemas"


@pytest.mark.parametrize("name", sorted(MODELS))
def test_committed_schema_is_up_to_date(name):
    path = ROOT / "schemas" / schema_filename(name)
    assert path.is_file(), f"{path} is missing; regenerate with `{REGENERATE}`"
    committed = json.loads(path.read_text())
    assert committed == schema(name), f"{path} is out of date; regenerate with `{REGENERATE}`"


def validator(name):
    doc = json.loads((ROOT / "schemas" / schema_filename(name)).read_text())
    jsonschema.Draft202012Validator.check_schema(doc)
    return jsonschema.Draft202012Validator(doc)


@pytest.mark.parametrize(
    "roadmap", sorted(SAMPLES.glob("*/roadmap.yaml")), ids=lambda p: p.parent.name
)
def test_sample_roadmaps_follow_the_schema(roadmap):
    validator("roadmap").validate(yaml.safe_load(roadmap.read_text()))


@pytest.mark.parametrize("snapshot", sample_snapshots(), ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_sample_snapshots_and_results_follow_the_schemas(snapshot):
    validator("snapshot").validate(json.loads(snapshot.read_text()))
    job = read_job(snapshot)
    data = result_to_dict(solve_snapshot(job.snapshot, job.pre.css))
    validator("result").validate(data)


def test_schema_rejects_unknown_keys():
    doc = {
        "vehicle": {"diameter": 1, "v_min": 0.1, "v_max": 1},
        "nodes": [{"id": "A", "x": 0, "y": 0}],
        "segments": [{"id": "s", "from": "A", "to": "A", "colour": "red"}],
    }
    with pytest.raises(jsonschema.ValidationError):
        validator("roadmap").validate(doc)
