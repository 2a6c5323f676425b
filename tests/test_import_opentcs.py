"""The openTCS plant model importer: the shared demo files and small models with known answers.

The demo plant and the sample model are read from ``../shared/data/opentcs`` and the tests that
need them skip where that folder is absent. Every roadmap an import returns must load with
:func:`load_roadmap`; lengths are checked against independent computations within stated
tolerances.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from conftest import DEMO01, examples
from hypothesis import given, settings
from hypothesis import strategies as st

from agvcoord.errors import InputError
from agvcoord.geometry.precompute import precompute
from agvcoord.io.importers import ImportResult
from agvcoord.io.importers.opentcs import BEZIER_SAMPLES, import_opentcs, parse_opentcs
from agvcoord.model.document import Document
from agvcoord.model.roadmap import Roadmap, load_roadmap

OPENTCS = Path(__file__).resolve().parents[2] / "shared" / "data" / "opentcs"

VEHICLE = (
    '<vehicle name="V1" energyLevelCritical="30" energyLevelGood="90" '
    'energyLevelFullyRecharged="95" energyLevelSufficientlyRecharged="45" maxVelocity="1200" '
    'maxReverseVelocity="600">'
    '<boundingBox length="800" width="600" height="500" referenceOffsetX="0" '
    'referenceOffsetY="0"/></vehicle>'
)


def shared(name: str) -> Path:
    """A file of ``../shared/data/opentcs``; Demo-01 from its copy in samples/, so that the
    tests of the demo plant run on a clone."""
    path = DEMO01 if name == DEMO01.name else OPENTCS / name
    if not path.is_file():
        pytest.skip(f"{path} is not here (the shared data folder is absent)")
    return path


def point(name: str, x: float, y: float) -> str:
    return (
        f'<point name="{name}" positionX="{x}" positionY="{y}" positionZ="0" '
        'vehicleOrientationAngle="NaN" type="HALT_POSITION">'
        '<maxVehicleBoundingBox length="1000" width="1000" height="1000" referenceOffsetX="0" '
        'referenceOffsetY="0"/></point>'
    )


def path(
    src: str,
    dst: str,
    *,
    length: float,
    v: int = 1000,
    rev: int = 0,
    locked: bool = False,
    kind: str = "DIRECT",
    controls: tuple[tuple[int, int], ...] = (),
    name: str | None = None,
) -> str:
    cps = "".join(f'<controlPoint x="{x}" y="{y}"/>' for x, y in controls)
    return (
        f'<path name="{name or f"{src} --- {dst}"}" sourcePoint="{src}" destinationPoint="{dst}" '
        f'length="{length}" maxVelocity="{v}" maxReverseVelocity="{rev}" '
        f'locked="{str(locked).lower()}">'
        f'<pathLayout connectionType="{kind}" layerId="0">{cps}</pathLayout></path>'
    )


def model(*parts: str, vehicles: str = VEHICLE, version: str = "7.0.0", scale: float = 50) -> str:
    layout = (
        f'<visualLayout name="VL" scaleX="{scale}" scaleY="{scale}">'
        '<layer id="0" ordinal="0" visible="true" name="Default layer" groupId="0"/>'
        '<layerGroup id="0" name="Default layer group" visible="true"/></visualLayout>'
    )
    return (
        '<?xml version="1.0" encoding="UTF-8" standalone="yes"?>\n'
        f'<model version="{version}" name="test">{"".join(parts)}{vehicles}{layout}</model>\n'
    )


def run(tmp_path: Path, text: str, **options: float) -> ImportResult:
    file = tmp_path / "model.xml"
    file.write_text(text, encoding="utf-8")
    return import_opentcs(file, **options)


def loaded(result: ImportResult) -> Roadmap:
    return load_roadmap(Document(result.roadmap, "<import>"))


def problems(tmp_path: Path, text: str, **options: float) -> list[tuple[str, str]]:
    with pytest.raises(InputError) as info:
        run(tmp_path, text, **options)
    return [(p.location, p.message) for p in info.value.problems]


def one_problem(tmp_path: Path, text: str, **options: float) -> tuple[str, str]:
    found = problems(tmp_path, text, **options)
    assert len(found) == 1, found
    return found[0]


def cubic_length(p0: complex, p1: complex, p2: complex, p3: complex) -> float:
    """Arc length of a cubic Bezier curve by Gauss-Legendre quadrature of |B'(t)|."""
    t, w = np.polynomial.legendre.leggauss(64)
    t = (t + 1) / 2
    u = 1 - t
    d = 3 * u * u * (p1 - p0) + 6 * u * t * (p2 - p1) + 3 * t * t * (p3 - p2)
    return float(np.sum(w * np.abs(d)) / 2)


# --- the shared files --------------------------------------------------------------------


def test_demo_plant_counts_loads_and_precomputes() -> None:
    file = shared("Demo-01.xml")
    result = import_opentcs(file)
    assert result.read == {"points": 59, "paths": 75, "vehicles": 4, "locations": 16, "blocks": 2}
    assert result.skipped == {}
    # All 75 paths are one-way (maxReverseVelocity 0): no reverse segment.
    assert len(result.roadmap["segments"]) == 75
    assert not any(s["id"].endswith("~rev") for s in result.roadmap["segments"])
    # Four 1000 x 1000 mm vehicles at 1000 mm/s, reference point at the centre.
    assert result.roadmap["vehicle"]["diameter"] == pytest.approx(math.sqrt(2), abs=1e-6)
    assert result.roadmap["vehicle"]["diameter"] >= math.sqrt(2)
    assert result.roadmap["vehicle"]["v_max"] == 1.0
    assert result.roadmap["vehicle"]["v_min"] == 0.1
    roadmap = loaded(result)
    assert len(roadmap.nodes) == 59 and len(roadmap.segments) == 75
    assert precompute(roadmap).summary()["segments"] == 75

    # Independent check of the straight paths: a length warning exactly where the file's
    # length is more than 1 % off the distance between the points.
    root = ET.parse(file).getroot()
    pos = {
        p.get("name"): (float(p.get("positionX", 0)), float(p.get("positionY", 0)))
        for p in root.iter("point")
    }
    for el in root.iter("path"):
        name = el.get("name")
        seg = roadmap.segments[name]
        (ax, ay), (bx, by) = pos[el.get("sourcePoint")], pos[el.get("destinationPoint")]
        chord = math.hypot(bx - ax, by - ay) / 1000
        assert seg.length >= chord - 1e-9  # a curve is never shorter than its chord
        assert seg.v_max == float(el.get("maxVelocity", 0)) / 1000
        warned = any(w.startswith(f'path "{name}": its length') for w in result.warnings)
        if el.find("pathLayout").get("connectionType") == "DIRECT":
            assert len(seg.points) == 2
            assert seg.length == pytest.approx(chord, rel=1e-9)
            off = abs(float(el.get("length")) / 1000 - chord) / chord
            assert warned == (off > 0.01), name


def test_plant_model_sample() -> None:
    result = import_opentcs(shared("PlantModelV7.sample.xml"))
    assert result.read == {"points": 15, "paths": 7, "vehicles": 1, "locations": 2, "blocks": 2}
    # The only path allowed backwards is locked. Block-0001 holds a location and that path
    # (members of no segment) and a point with no path to itself: no segment, as Block-0002,
    # which is empty.
    assert result.skipped == {
        "paths locked": 1,
        "block members not in the roadmap": 2,
        "blocks holding no segment": 2,
    }
    assert result.blocks == {}
    assert result.stations == [
        {"location": "Location-0001", "node": "Point-0013", "type": "LType-0001"}
    ]
    segments = {s["id"]: s for s in result.roadmap["segments"]}
    assert len(segments) == 6
    # 1500 x 600 mm, its reference point 10 mm and 20 mm off the box's centre.
    assert result.roadmap["vehicle"]["diameter"] == pytest.approx(
        2 * math.hypot(760, 320) / 1000, abs=1e-6
    )
    assert result.roadmap["vehicle"]["v_max"] == 1.5
    # POLYPATH: the control points, pixels of 50 mm with y down, are the via points.
    assert segments["Point-0007 --- Point-0008"]["via"] == [[23.0, 6.0], [24.5, 7.5]]
    # BEZIER_3: two cubic curves joined at the third control point (31.0 m, 7.0 m).
    bezier3 = segments["Point-0011 --- Point-0012"]["via"]
    assert len(bezier3) == 2 * (BEZIER_SAMPLES - 1) + 1
    assert bezier3[BEZIER_SAMPLES - 1] == [32.95, 7.0]
    assert "via" not in segments["Point-0003 --- Point-0004"]  # ELBOW: straight
    assert any('"Point-0003 --- Point-0004" is drawn ELBOW' in w for w in result.warnings)
    assert any('"Point-0005 --- Point-0006" is drawn SLANTED' in w for w in result.warnings)
    assert any('"Point-0013 --- Point-0014" is locked' in w for w in result.warnings)
    roadmap = loaded(result)
    assert precompute(roadmap).summary()["segments"] == 6


# --- small models ------------------------------------------------------------------------


def test_straight_path_one_way(tmp_path: Path) -> None:
    result = run(
        tmp_path, model(point("A", 0, 0), point("B", 10000, 0), path("A", "B", length=10000))
    )
    assert result.roadmap["nodes"] == [
        {"id": "A", "x": 0.0, "y": 0.0},
        {"id": "B", "x": 10.0, "y": 0.0},
    ]
    assert result.roadmap["segments"] == [{"id": "A --- B", "from": "A", "to": "B", "v_max": 1.0}]
    assert result.warnings == [] and result.skipped == {}
    # 800 x 600 mm: a disc of 1 m; the fastest vehicle's 1200 mm/s.
    assert result.roadmap["vehicle"] == {"diameter": 1.0, "v_min": 0.1, "v_max": 1.2}
    assert result.roadmap["name"] == "test"
    assert loaded(result).segments["A --- B"].length == pytest.approx(10.0)


def test_straight_path_both_ways(tmp_path: Path) -> None:
    result = run(
        tmp_path,
        model(point("A", 0, 0), point("B", 0, 5000), path("A", "B", length=5000, rev=500)),
    )
    assert result.roadmap["segments"] == [
        {"id": "A --- B", "from": "A", "to": "B", "v_max": 1.0},
        {"id": "A --- B~rev", "from": "B", "to": "A", "v_max": 0.5},
    ]
    roadmap = loaded(result)
    assert roadmap.segments["A --- B~rev"].length == pytest.approx(5.0)


def test_bezier_quarter_circle(tmp_path: Path) -> None:
    # A quarter circle of radius 5 m about the origin, from (5, 0) to (0, 5), as a cubic with
    # control points 0.55 R along the tangents: (5000, 2750) and (2750, 5000) mm, which at
    # 50 mm per pixel with y down are (100, -55) and (55, -100).
    text = model(
        point("A", 5000, 0),
        point("B", 0, 5000),
        path("A", "B", length=7854, rev=700, kind="BEZIER", controls=((100, -55), (55, -100))),
    )
    result = run(tmp_path, text)
    assert result.warnings == []
    seg = loaded(result).segments["A --- B"]
    exact = cubic_length(5000, 5000 + 2750j, 2750 + 5000j, 5000j) / 1000
    assert seg.length == pytest.approx(exact, rel=1e-3)
    assert seg.length == pytest.approx(math.pi / 2 * 5.0, rel=0.01)
    assert len(seg.points) == BEZIER_SAMPLES + 1
    # The curve bulges away from the origin (y up): its middle is near (R cos 45, R sin 45).
    middle = seg.points[BEZIER_SAMPLES // 2]
    assert np.hypot(*middle) == pytest.approx(5.0, rel=0.01)
    assert middle[0] > 3 and middle[1] > 3
    back = loaded(result).segments["A --- B~rev"]
    assert np.allclose(back.points, seg.points[::-1])
    assert back.v_max == 0.7


def test_length_attribute_off_by_more_than_one_percent_is_warned(tmp_path: Path) -> None:
    text = model(
        point("A", 0, 0),
        point("B", 10000, 0),
        point("C", 10000, 10000),
        path("A", "B", length=10500),  # 5 % too long
        path("B", "C", length=10050),  # 0.5 %: within the tolerance
    )
    result = run(tmp_path, text)
    assert len(result.warnings) == 1
    assert result.warnings[0].startswith('path "A --- B": its length attribute, 10500 mm')
    assert "5.0% longer than its geometry, 10000 mm" in result.warnings[0]
    assert loaded(result).segments["A --- B"].length == pytest.approx(10.0)


def test_zero_speed_directions(tmp_path: Path) -> None:
    text = model(
        point("A", 0, 0),
        point("B", 10000, 0),
        point("C", 20000, 0),
        path("A", "B", length=10000, v=0, rev=0),  # no direction: skipped
        path("B", "C", length=10000, v=0, rev=800),  # backwards only
        path("A", "C", length=20000),
    )
    result = run(tmp_path, text)
    assert result.skipped == {"paths with no allowed direction": 1}
    assert result.roadmap["segments"] == [
        {"id": "B --- C~rev", "from": "C", "to": "B", "v_max": 0.8},
        {"id": "A --- C", "from": "A", "to": "C", "v_max": 1.0},
    ]
    loaded(result)


def test_path_between_points_at_the_same_position_is_skipped(tmp_path: Path) -> None:
    text = model(
        point("A", 0, 0),
        point("A2", 0, 0),
        point("B", 4000, 0),
        path("A", "A2", length=1),
        path("A", "B", length=4000),
    )
    result = run(tmp_path, text)
    assert result.skipped == {"paths joining points at the same position": 1}
    assert [s["id"] for s in result.roadmap["segments"]] == ["A --- B"]
    assert any(w.startswith('path "A --- A2" joins') for w in result.warnings)
    loaded(result)


def test_locked_path_is_skipped(tmp_path: Path) -> None:
    text = model(
        point("A", 0, 0),
        point("B", 4000, 0),
        path("A", "B", length=4000, locked=True),
        path("B", "A", length=4000),
    )
    result = run(tmp_path, text)
    assert result.skipped == {"paths locked": 1}
    assert [s["id"] for s in result.roadmap["segments"]] == ["B --- A"]


def test_speed_options(tmp_path: Path) -> None:
    text = model(point("A", 0, 0), point("B", 4000, 0), path("A", "B", length=4000))
    result = run(tmp_path, text, v_max=0.5, diameter=0.7)
    assert result.roadmap["vehicle"] == {"diameter": 0.7, "v_min": 0.05, "v_max": 0.5}
    result = run(tmp_path, text, v_min=0.3)
    assert result.roadmap["vehicle"]["v_min"] == 0.3
    _, message = one_problem(tmp_path, text, v_min=1.5)  # the vehicles' v_max is 1.2
    assert message == (
        "v_min 1.5 m/s (option v_min) must be below v_max 1.2 m/s (the fastest vehicle's "
        "maxVelocity); give a lower v_min or a higher v_max"
    )
    _, message = one_problem(tmp_path, text, v_min=0.5, v_max=0.5)
    assert message.startswith("v_min 0.5 m/s (option v_min) must be below v_max 0.5 m/s (option")
    _, message = one_problem(tmp_path, text, diameter=0.0)
    assert message == "option diameter must be a positive finite number [m], not 0.0"


def test_segments_slower_than_v_min_are_warned(tmp_path: Path) -> None:
    text = model(point("A", 0, 0), point("B", 4000, 0), path("A", "B", length=4000, v=50))
    result = run(tmp_path, text)
    slow = [s["id"] for s in result.roadmap["segments"] if s["v_max"] < 0.1]
    [warning] = [w for w in result.warnings if "less than v_min 0.1 m/s" in w]
    assert slow and all(repr(sid) in warning for sid in slow)
    assert "give a lower v_min" in warning


def test_no_vehicle(tmp_path: Path) -> None:
    text = model(
        point("A", 0, 0), point("B", 4000, 0), path("A", "B", length=4000, v=800), vehicles=""
    )
    _, message = one_problem(tmp_path, text)
    assert "no vehicle with a size" in message and "give diameter" in message
    result = run(tmp_path, text, diameter=1.0)
    assert result.roadmap["vehicle"]["v_max"] == 0.8  # the fastest path's
    assert any("no vehicle gives a maxVelocity" in w for w in result.warnings)


def test_old_layout_with_attributes(tmp_path: Path) -> None:
    # Model version 0.0.5: xPosition/yPosition, a vehicle length, no width.
    text = """<?xml version="1.0" encoding="UTF-8"?>
<model version="0.0.5" name="old">
  <point name="A" xPosition="0" yPosition="0" type="HALT_POSITION">
    <pointLayout xPosition="0" yPosition="0" xLabelOffset="-10" yLabelOffset="-20" layerId="0"/>
  </point>
  <point name="B" xPosition="6000" yPosition="0" type="HALT_POSITION"/>
  <path name="A-B" sourcePoint="A" destinationPoint="B" maxVelocity="900"
        maxReverseVelocity="900" locked="false">
    <pathLayout connectionType="POLYPATH" layerId="0"><controlPoint x="60" y="-40"/></pathLayout>
  </path>
  <vehicle name="V" length="1000" maxVelocity="900" maxReverseVelocity="0"/>
</model>
"""
    result = run(tmp_path, text)
    assert result.read["points"] == 2 and result.read["vehicles"] == 1
    assert result.roadmap["vehicle"]["diameter"] == pytest.approx(math.sqrt(2), abs=1e-6)
    assert any("as wide as it is long" in w for w in result.warnings)
    segments = {s["id"]: s for s in result.roadmap["segments"]}
    assert segments["A-B"]["via"] == [[3.0, 2.0]]
    assert segments["A-B~rev"]["via"] == [[3.0, 2.0]]
    assert loaded(result).segments["A-B"].length == pytest.approx(2 * math.hypot(3, 2))


def test_oldest_layout_shapes_fitted_onto_the_points(tmp_path: Path) -> None:
    # Model version 0.0.2 keeps path shapes and drawing positions in modelLayoutElements. Here
    # the drawing is at half the size of the model: B is drawn at 5 m, though it is at 10 m.
    text = """<?xml version="1.0" encoding="UTF-8"?>
<model version="0.0.2" name="oldest">
  <point name="A" xPosition="0" yPosition="0" type="HALT_POSITION"/>
  <point name="B" xPosition="10000" yPosition="0" type="HALT_POSITION"/>
  <path name="A --- B" sourcePoint="A" destinationPoint="B" length="12000" routingCost="1"
        maxVelocity="1000" maxReverseVelocity="0" locked="false"/>
  <vehicle name="V" length="1000" maxVelocity="1000"/>
  <visualLayout name="VLayout" scaleX="50.0" scaleY="50.0">
    <modelLayoutElement visualizedObjectName="A" layer="0">
      <property name="POSITION_X" value="0"/><property name="POSITION_Y" value="0"/>
    </modelLayoutElement>
    <modelLayoutElement visualizedObjectName="B" layer="0">
      <property name="POSITION_X" value="5000"/><property name="POSITION_Y" value="0"/>
    </modelLayoutElement>
    <modelLayoutElement visualizedObjectName="A --- B" layer="0">
      <property name="CONN_TYPE" value="BEZIER"/>
      <property name="CONTROL_POINTS" value="50,-50;50,-50"/>
    </modelLayoutElement>
  </visualLayout>
</model>
"""
    result = run(tmp_path, text)
    # Drawn control point (2.5 m, 2.5 m) lands on (5 m, 5 m); the curve's middle is then
    # (a + 3 c + 3 c + b) / 8 = (5 m, 3.75 m).
    via = result.roadmap["segments"][0]["via"]
    assert via[BEZIER_SAMPLES // 2 - 1] == pytest.approx([5.0, 3.75])
    assert any("moved, turned and scaled onto the points" in w for w in result.warnings)
    seg = loaded(result).segments["A --- B"]
    assert seg.length == pytest.approx(
        cubic_length(0, 5000 + 5000j, 5000 + 5000j, 10000) / 1000, rel=1e-3
    )


# --- bad files -----------------------------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError) as info:
        import_opentcs(tmp_path / "nowhere.xml")
    [problem] = info.value.problems
    assert (problem.location, problem.message) == ("", "no such file")


def test_malformed_xml(tmp_path: Path) -> None:
    where, message = one_problem(tmp_path, '<model version="7.0.0" name="m">\n<point>\n</model>')
    assert where == "line 3 column 3"
    assert message.startswith("not well-formed XML: mismatched tag")


def test_empty_file(tmp_path: Path) -> None:
    _, message = one_problem(tmp_path, "")
    assert message.startswith("not well-formed XML: no element found")


def test_doctype_is_refused(tmp_path: Path) -> None:
    laughs = (
        '<?xml version="1.0"?>\n<!DOCTYPE model [<!ENTITY a "aaaaaaaaaa">'
        '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;"><!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">]>'
        '<model version="7.0.0" name="&c;"/>'
    )
    _, message = one_problem(tmp_path, laughs)
    assert "document type declaration" in message


def test_wrong_root_element(tmp_path: Path) -> None:
    where, message = one_problem(tmp_path, "<html><body/></html>")
    assert where == "root element"
    assert "not <model>" in message and "not an openTCS plant model" in message


def test_a_namespace_on_the_model_is_read_through(tmp_path: Path) -> None:
    """A plant model with a default namespace (added by some XML tool) imports as without."""
    text = shared("Demo-01.xml").read_text(encoding="utf-8")
    spaced = text.replace("<model ", '<model xmlns="http://www.opentcs.org/model" ', 1)
    assert spaced != text
    plain = import_opentcs(shared("Demo-01.xml"))
    assert run(tmp_path, spaced).roadmap == plain.roadmap


def test_wrong_root_element_in_a_namespace(tmp_path: Path) -> None:
    where, message = one_problem(tmp_path, '<svg xmlns="http://www.w3.org/2000/svg"/>')
    assert where == "root element"
    assert message.startswith("the root element is <svg>, not <model>")


@pytest.mark.parametrize(
    ("attrs", "phrase"),
    [('name="m"', "not a version like"), ('version="5.0.0" name="m"', "model version 5.0.0 is")],
)
def test_unknown_model_version(tmp_path: Path, attrs: str, phrase: str) -> None:
    where, message = one_problem(tmp_path, f"<model {attrs}/>")
    assert where == "model" and phrase in message


def test_faults_in_the_model_are_located(tmp_path: Path) -> None:
    text = model(
        point("A", 0, 0),
        point("B", 4000, 0),
        point("A", 1, 1),
        path("A", "B", length=4000, v=-5),
        path("A", "Z", length=4000),
        path("A", "B", length=4000, kind="SPLINE", name="curvy"),
        path("A", "B", length=4000, kind="BEZIER", controls=((1, 1),) * 3, name="three"),
    )
    found = problems(tmp_path, text)
    assert found == [
        ('point "A"', "the point name 'A' is used twice; names must be unique"),
        ('path "A --- B"', "maxVelocity='-5' is not a number of 0 or more"),
        ('path "A --- Z"', "destinationPoint='Z' names no point of the model"),
        (
            'path "curvy"',
            "connection type 'SPLINE' is not one of DIRECT, ELBOW, SLANTED, "
            "POLYPATH, BEZIER, BEZIER_3",
        ),
        ('path "three"', "a BEZIER path needs 1 or 2 control points, this one has 3"),
    ]


def test_no_usable_path(tmp_path: Path) -> None:
    text = model(point("A", 0, 0), point("B", 4000, 0), path("A", "B", length=4000, v=0))
    _, message = one_problem(tmp_path, text)
    assert "no path can become a segment (1 paths with no allowed direction)" in message


@settings(max_examples=examples(200))
@given(
    data=st.binary(max_size=300)
    | st.builds(
        lambda text, cut, junk: (text[:cut] + junk).encode(),
        st.just(model(point("A", 0, 0), point("B", 4000, 0), path("A", "B", length=4000))),
        st.integers(0, 1200),
        st.text(max_size=20),
    )
)
def test_any_bytes_give_a_roadmap_or_an_input_error(data: bytes) -> None:
    try:
        result = parse_opentcs(data, "<fuzz>")
    except InputError as exc:
        assert exc.problems and all(p.source == "<fuzz>" for p in exc.problems)
        return
    loaded(result)
