"""The third-party files shipped with agvcoord are the official ones, unchanged, each with its
licence and attribution beside it.

The comparison needs the official copies in ``../shared/data`` and skips without them; the
licence and attribution checks run everywhere.
"""

from __future__ import annotations

import json

import pytest
from conftest import DEMO01, SHARED_DATA

from agvcoord.io.vda5050.official import SCHEMAS, VERSIONS, shipped_schema

#: Where each shipped version's schemas come from in ../shared/data/vda5050.
OFFICIAL_FOLDERS = {"2.1.0": "2.1.0", "3.0.0": "3.0.0-main"}


def official(*parts: str):
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} is not here to compare with")
    return path


@pytest.mark.parametrize("version", VERSIONS)
def test_the_shipped_schemas_are_the_official_files_unchanged(version):
    folder = official("vda5050", OFFICIAL_FOLDERS[version])
    shipped = sorted(p.name for p in (SCHEMAS / version).iterdir())
    assert shipped == sorted(p.name for p in folder.iterdir())
    for name in shipped:
        assert (SCHEMAS / version / name).read_bytes() == (folder / name).read_bytes(), name


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("message", ["order", "instantActions", "state", "connection"])
def test_every_shipped_schema_is_a_valid_json_schema(version, message):
    import jsonschema

    schema = json.loads(shipped_schema(version, message).read_text(encoding="utf-8"))
    jsonschema.validators.validator_for(schema).check_schema(schema)


def test_the_schemas_carry_their_licence_and_origin():
    assert "Verband der Automobilindustrie" in (SCHEMAS / "LICENSE.txt").read_text()
    sources = (SCHEMAS / "SOURCES.md").read_text()
    assert "main branch" in sources and "tag 2.1.0" in sources
    if (SHARED_DATA / "vda5050" / "LICENSE.txt").is_file():
        licence = (SHARED_DATA / "vda5050" / "LICENSE.txt").read_bytes()
        assert (SCHEMAS / "LICENSE.txt").read_bytes() == licence


def test_the_demo_plant_is_the_official_file_unchanged():
    folder = official("opentcs")
    for name in ("Demo-01.xml", "Demo-01.xml.license", "CC-BY-4.0.txt"):
        assert (DEMO01.parent / name).read_bytes() == (folder / name).read_bytes(), name


def test_the_demo_plant_carries_its_licence_and_attribution():
    notice = (DEMO01.parent / "Demo-01.xml.license").read_text()
    assert "The openTCS Authors" in notice and "CC-BY-4.0" in notice
    assert "Attribution 4.0 International" in (DEMO01.parent / "CC-BY-4.0.txt").read_text()
    readme = (DEMO01.parent / "README.md").read_text()
    assert "The openTCS Authors" in readme and "unchanged" in readme
