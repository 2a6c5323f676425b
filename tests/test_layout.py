"""Roadmap documents as text and on disk (agvcoord.io.layout)."""

from __future__ import annotations

import json

import pytest
import yaml

import agvcoord.io.disk
from agvcoord.errors import InputError
from agvcoord.io.layout import import_layout, roadmap_text, write_roadmap

ROADMAP = {
    "name": "line",
    "vehicle": {"diameter": 1.0, "v_min": 0.2, "v_max": 1.5},
    "nodes": [{"id": "A", "x": 0.0, "y": 0.0}, {"id": "B", "x": 4.0, "y": 0.0}],
    "segments": [{"id": "s1", "from": "A", "to": "B", "via": [[2.0, 1.0]]}],
}


def test_the_text_reads_back_as_the_document():
    assert json.loads(roadmap_text(ROADMAP, "json")) == ROADMAP
    text = roadmap_text(ROADMAP, "yaml", "# made by a test\n")
    assert text.startswith("# made by a test\n")
    assert yaml.safe_load(text) == ROADMAP
    assert list(yaml.safe_load(text)) == list(ROADMAP)  # the keys keep their order


@pytest.mark.parametrize("name", ["r.yaml", "r.json", "r.YML"])
def test_write_roadmap_picks_the_format_by_the_name(tmp_path, name):
    path = tmp_path / name
    write_roadmap(ROADMAP, path, "# header\n")
    text = path.read_text(encoding="utf-8")
    assert (yaml.safe_load(text) if name != "r.json" else json.loads(text)) == ROADMAP
    assert text.startswith("{") == (name == "r.json")


def test_a_roadmap_too_large_to_read_back_is_not_written(tmp_path, monkeypatch):
    monkeypatch.setattr(agvcoord.io.disk, "MAX_DOCUMENT_BYTES", 50)
    path = tmp_path / "r.yaml"
    with pytest.raises(InputError, match="nothing was written"):
        write_roadmap(ROADMAP, path)
    assert not path.exists()


def test_an_unknown_layout_format_names_the_formats(tmp_path):
    with pytest.raises(ValueError, match="opentcs, lif, movingai"):
        import_layout("dxf", tmp_path / "plan.dxf")
