"""Tests of the VDMA LIF 1.0 importer: the specification's examples, NURBS hand cases, bad files."""

from __future__ import annotations

import copy
import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import examples
from hypothesis import given, settings
from hypothesis import strategies as st

from agvcoord.errors import InputError
from agvcoord.geometry.precompute import precompute
from agvcoord.io.importers import ImportResult
from agvcoord.io.importers.lif import import_lif, lif_to_roadmap
from agvcoord.io.importers.nurbs import TRAJECTORY_SAMPLES, nurbs_points, sample_nurbs
from agvcoord.model.document import Document
from agvcoord.model.roadmap import Roadmap, load_roadmap

LIF = Path(__file__).resolve().parents[2] / "shared" / "data" / "lif"
EXAMPLES = LIF / "examples"
needs_lif = pytest.mark.skipif(
    not EXAMPLES.is_dir(), reason="the LIF examples are not here (../shared/data/lif)"
)

GROUND, UPPER = "Layout_Ground_Level", "Layout_Upper_Level"


def _load(result: ImportResult) -> Roadmap:
    """The imported roadmap, validated as a roadmap file would be, and precomputed."""
    roadmap = load_roadmap(Document(result.roadmap, "<import>"))
    precompute(roadmap)
    return roadmap


def _lif(nodes: list[Any], edges: list[Any], **layout: Any) -> dict[str, Any]:
    return {
        "metaInformation": {
            "projectIdentification": "test",
            "creator": "agvcoord tests",
            "exportTimestamp": "2025-01-01T00:00:00.00Z",
            "lifVersion": "1.0.0",
        },
        "layouts": [
            {
                "layoutId": "L1",
                "layoutVersion": "1",
                "nodes": nodes,
                "edges": edges,
                "stations": [],
                **layout,
            }
        ],
    }


def _node(nid: str, x: float, y: float, *types: str) -> dict[str, Any]:
    return {
        "nodeId": nid,
        "nodePosition": {"x": x, "y": y},
        "vehicleTypeNodeProperties": [{"vehicleTypeId": t} for t in types or ("T1",)],
    }


def _edge(eid: str, start: str, end: str, *props: dict[str, Any]) -> dict[str, Any]:
    return {
        "edgeId": eid,
        "startNodeId": start,
        "endNodeId": end,
        "vehicleTypeEdgeProperties": list(props or ({"vehicleTypeId": "T1"},)),
    }


def _prop(vehicle_type: str = "T1", **extra: Any) -> dict[str, Any]:
    return {"vehicleTypeId": vehicle_type, "rotationAllowed": False, **extra}


def _write(tmp_path: Path, data: Any, name: str = "layout.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def _problems(exc: pytest.ExceptionInfo[InputError]) -> list[tuple[str, str]]:
    return [(p.location, p.message) for p in exc.value.problems]


# --- the specification's examples ------------------------------------------------------------

# file, layout, read counts, nodes and segments written, warnings
OFFICIAL = [
    ("10.01_forward-edge", None, (1, 2, 1, 0, 0), 2, 1, 4),
    ("10.02_bidirectional-edge", None, (1, 2, 2, 0, 0), 2, 2, 4),
    ("10.04_omnidirectional-edge", None, (1, 2, 2, 0, 0), 2, 2, 4),
    ("10.05_multiple-layouts-in-one-lif", GROUND, (2, 2, 1, 0, 0), 2, 1, 4),
    ("10.05_multiple-layouts-in-one-lif", UPPER, (2, 2, 1, 0, 0), 2, 1, 4),
    ("10.07_station-with-two-nodes", None, (1, 5, 6, 1, 0), 5, 6, 4),
    ("10.17_edge-with-trajectory-definition", None, (1, 2, 2, 0, 2), 2, 2, 6),
]


def _example(name: str) -> Path:
    return EXAMPLES / f"LIF-1.0_example_{name}.json"


@needs_lif
@pytest.mark.parametrize(("name", "layout", "counts", "nodes", "segments", "warnings"), OFFICIAL)
def test_official_example_imports(
    name: str,
    layout: str | None,
    counts: tuple[int, ...],
    nodes: int,
    segments: int,
    warnings: int,
) -> None:
    result = import_lif(_example(name), layout=layout)
    keys = ("layouts", "nodes", "edges", "stations", "trajectories")
    assert tuple(result.read[k] for k in keys) == counts
    assert result.read["vehicle types"] == 1
    assert len(result.roadmap["nodes"]) == nodes
    assert len(result.roadmap["segments"]) == segments
    assert len(result.warnings) == warnings, result.warnings
    roadmap = _load(result)
    # Every edge became the segment of its edgeId, directed start -> end, as in the file.
    data = json.loads(_example(name).read_text(encoding="utf-8"))
    lay = next(lay for lay in data["layouts"] if layout in (None, lay["layoutId"]))
    assert {e["edgeId"]: (e["startNodeId"], e["endNodeId"]) for e in lay["edges"]} == {
        s.id: (s.start, s.end) for s in roadmap.segments.values()
    }
    for node in lay["nodes"]:
        pos = node["nodePosition"]
        assert roadmap.nodes[node["nodeId"]] == (pos["x"], pos["y"])
    # No maxSpeed anywhere, no vehicle geometry: the defaults, each with its warning.
    assert result.roadmap["vehicle"] == {"diameter": 1.0, "v_min": 0.1, "v_max": 1.0}
    assert any("vehicle geometry" in w for w in result.warnings)
    assert any("maxSpeed" in w for w in result.warnings)
    assert any("lifVersion is '0.11.0'" in w for w in result.warnings)


@needs_lif
@pytest.mark.parametrize("name", sorted({row[0] for row in OFFICIAL}))
def test_official_schema_deviations_are_warnings(name: str) -> None:
    """Each way an example breaks LIF.schema (checked by jsonschema) is warned about."""
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads((LIF / "LIF.schema").read_text(encoding="utf-8"))
    data = json.loads(_example(name).read_text(encoding="utf-8"))
    errors = list(jsonschema.Draft7Validator(schema).iter_errors(data))
    assert errors, "the examples all break the schema somewhere; the test expects it"
    for error in errors:
        index = error.absolute_path[1]
        layout = data["layouts"][index]["layoutId"] if len(data["layouts"]) > 1 else None
        warnings = import_lif(_example(name), layout=layout).warnings
        if error.validator == "required" and "'stations'" in error.message:
            assert f"layouts[{index}].stations: no `stations` list" in "\n".join(warnings)
        elif error.validator == "type" and error.absolute_path[-1] == "stationHeight":
            assert any("stationHeight given as a string" in w for w in warnings)
        else:
            pytest.fail(f"a schema error the importer does not speak of: {error.message}")


@needs_lif
def test_multiple_layouts_need_a_choice() -> None:
    path = _example("10.05_multiple-layouts-in-one-lif")
    with pytest.raises(InputError) as exc:
        import_lif(path)
    [(location, message)] = _problems(exc)
    assert location == "layouts"
    assert GROUND in message and UPPER in message and "--layout" in message
    with pytest.raises(InputError) as exc:
        import_lif(path, layout="Basement")
    [(location, message)] = _problems(exc)
    assert "'Basement'" in message and GROUND in message and UPPER in message
    ground = import_lif(path, layout=GROUND)
    upper = import_lif(path, layout=UPPER)
    assert [n["id"] for n in ground.roadmap["nodes"]] == ["N1", "N2"]
    assert [n["id"] for n in upper.roadmap["nodes"]] == ["N101", "N102"]
    assert ground.roadmap["name"] == "Name of Layout Ground Level"


@needs_lif
def test_official_trajectory_example_does_not_touch_its_nodes() -> None:
    """Example 10.17's curves run from (0, 0) to (3.6, 0), its nodes sit at x = 5 and x = 15.

    Drawn as given, the path would jump 5 m to the curve and 11.4 m back: the edges are
    imported straight, and the warnings say why.
    """
    result = import_lif(_example("10.17_edge-with-trajectory-definition"))
    assert result.skipped == {"trajectories not ending at their nodes (edges kept straight)": 2}
    assert all("via" not in s for s in result.roadmap["segments"])
    off = [w for w in result.warnings if "the edge was imported straight" in w]
    assert len(off) == 2
    assert "'N1-N2'" in off[0] and "5 m and 11.4 m" in off[0]


@needs_lif
def test_official_trajectory_example_on_its_nodes_gives_via_points(tmp_path: Path) -> None:
    """With its nodes moved onto the ends of its curves, example 10.17 imports the curves."""
    data = json.loads(_example("10.17_edge-with-trajectory-definition").read_text("utf-8"))
    lay = data["layouts"][0]
    lay["nodes"][0]["nodePosition"] = {"x": 0.0, "y": 0.0}
    lay["nodes"][1]["nodePosition"] = {"x": 3.6, "y": 0.0}
    result = import_lif(_write(tmp_path, data))
    assert result.skipped == {}
    forth, back = result.roadmap["segments"]
    # 20 equal parameter steps, plus the interior knot 0.5 (one of them): 19 interior points.
    assert len(forth["via"]) == len(back["via"]) == TRAJECTORY_SAMPLES - 1
    assert all(y > 0 for _, y in forth["via"]) and all(y < 0 for _, y in back["via"])
    # The via points are points of the curve, and the curve is symmetric about x = 1.8.
    traj = lay["edges"][0]["vehicleTypeEdgeProperties"][0]["trajectory"]
    ctrl = [(p["x"], p["y"]) for p in traj["controlPoints"]]
    u = np.linspace(0, 1, TRAJECTORY_SAMPLES + 1)[1:-1]
    expected = nurbs_points(traj["degree"], traj["knotVector"], ctrl, None, u)
    np.testing.assert_allclose(forth["via"], expected, atol=1e-6)
    np.testing.assert_allclose(expected[:, 0] + expected[::-1, 0], 3.6, atol=1e-12)
    roadmap = _load(result)
    # The curved edges are longer than the 3.6 m chord, and the two no longer overlap.
    assert roadmap.segments["N1-N2"].length > 3.6 + 1.0
    assert roadmap.segments["N2-N1"].length == pytest.approx(roadmap.segments["N1-N2"].length)


# --- NURBS -------------------------------------------------------------------------------------


def _on_polygon(point: np.ndarray, polygon: np.ndarray) -> float:
    """Distance from a point to a polyline."""
    best = math.inf
    for a, b in itertools.pairwise(polygon):
        ab = b - a
        s = np.clip(np.dot(point - a, ab) / np.dot(ab, ab), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(point - (a + s * ab))))
    return best


def test_degree_one_nurbs_is_its_control_polygon() -> None:
    ctrl = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 3.0], [-1.0, 4.0]])
    knots = [0.0, 0.0, 0.2, 0.7, 1.0, 1.0]
    for weights in (None, [1.0, 3.0, 0.5, 2.0]):
        curve = sample_nurbs(1, knots, ctrl, weights)
        # The corners are the curve at its interior knots: all kept, in order.
        corners = [int(np.argmin(np.linalg.norm(curve - c, axis=1))) for c in ctrl]
        assert corners == sorted(corners) and corners[0] == 0 and corners[-1] == len(curve) - 1
        np.testing.assert_allclose(curve[corners], ctrl, atol=1e-12)
        assert max(_on_polygon(p, ctrl) for p in curve) < 1e-12
    # Without weights the parameter runs linearly along each leg.
    np.testing.assert_allclose(nurbs_points(1, knots, ctrl, None, [0.1, 0.45]), [[1, 0], [2, 1.5]])


def test_quarter_circle_is_exact() -> None:
    radius = 2.5
    ctrl = [(radius, 0.0), (radius, radius), (0.0, radius)]
    weights = [1.0, math.sqrt(2) / 2, 1.0]
    u = np.linspace(0.0, 1.0, 101)
    curve = nurbs_points(2, [0, 0, 0, 1, 1, 1], ctrl, weights, u)
    np.testing.assert_allclose(np.hypot(curve[:, 0], curve[:, 1]), radius, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        curve[[0, 50, -1]], [[radius, 0], [radius / 2**0.5] * 2, [0, radius]]
    )
    angles = np.arctan2(curve[:, 1], curve[:, 0])
    assert np.all(np.diff(angles) > 0)  # from (R, 0) to (0, R), without turning back
    # With all weights 1 the same control points give a parabola, outside the circle.
    parabola = nurbs_points(2, [0, 0, 0, 1, 1, 1], ctrl, None, [0.5])
    assert np.hypot(*parabola[0]) > radius  # (0.75 R, 0.75 R): 1.06 R, not R


@pytest.mark.parametrize(
    ("degree", "knots", "ctrl", "weights", "complaint"),
    [
        (2, [0, 0, 0, 1, 1], [(0, 0), (1, 1), (2, 0)], None, "knot vector has 5 values"),
        (3, [0, 0, 0, 0, 1, 1, 1], [(0, 0), (1, 1), (2, 0)], None, "at least 4 control points"),
        (1, [0, 0.5, 0.2, 1], [(0, 0), (1, 1)], None, "non-decreasing"),
        (1, [0, 0, 0, 0], [(0, 0), (1, 1)], None, "domain"),
        (1, [0, 0, 1, 1], [(0, 0), (1, 1)], [1, 0], "weights must be positive"),
        (0, [0, 1], [(0, 0)], None, "degree 0"),
    ],
)
def test_bad_nurbs_is_refused(
    degree: int, knots: list[float], ctrl: list[Any], weights: Any, complaint: str
) -> None:
    with pytest.raises(ValueError, match=complaint):
        sample_nurbs(degree, knots, ctrl, weights)


@st.composite
def _clamped_nurbs(draw: st.DrawFn) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    degree = draw(st.integers(1, 4))
    n = draw(st.integers(degree + 1, degree + 5))
    inner = sorted(
        draw(st.lists(st.floats(0.01, 0.99), min_size=n - degree - 1, max_size=n - degree - 1))
    )
    knots = np.array([0.0] * (degree + 1) + inner + [1.0] * (degree + 1))
    coord = st.floats(-50, 50, allow_nan=False)
    ctrl = np.array(draw(st.lists(st.tuples(coord, coord), min_size=n, max_size=n)))
    weights = np.array(draw(st.lists(st.floats(0.05, 20), min_size=n, max_size=n)))
    return degree, knots, ctrl, weights


@settings(max_examples=examples(150))
@given(_clamped_nurbs())
def test_clamped_nurbs_ends_at_its_end_points_and_stays_in_the_hull(
    curve: tuple[int, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    degree, knots, ctrl, weights = curve
    points = sample_nurbs(degree, knots, ctrl, weights)
    np.testing.assert_allclose(points[[0, -1]], ctrl[[0, -1]], atol=1e-9)
    # Positive weights keep the curve in the control points' convex hull: test it on the
    # bounding box and on random directions.
    for direction in np.random.default_rng(0).normal(size=(8, 2)):
        assert (points @ direction).max() <= (ctrl @ direction).max() + 1e-9
        assert (points @ direction).min() >= (ctrl @ direction).min() - 1e-9


# --- own fixtures ----------------------------------------------------------------------------


def _quarter_circle_lif(radius: float) -> dict[str, Any]:
    trajectory = {
        "degree": 2,
        "knotVector": [0, 0, 0, 1, 1, 1],
        "controlPoints": [
            {"x": radius, "y": 0},
            {"x": radius, "y": radius, "weight": math.sqrt(2) / 2},
            {"x": 0, "y": radius},
        ],
    }
    return _lif(
        [_node("A", radius, 0), _node("B", 0, radius)],
        [
            _edge("arc", "A", "B", _prop(maxSpeed=1.2, trajectory=trajectory)),
            _edge("chord", "B", "A", _prop(maxSpeed=2.0)),
        ],
    )


def test_quarter_circle_trajectory_becomes_via_points(tmp_path: Path) -> None:
    radius = 3.0
    result = import_lif(_write(tmp_path, _quarter_circle_lif(radius)), diameter=0.5)
    arc, chord = result.roadmap["segments"]
    assert "via" not in chord
    assert len(arc["via"]) == TRAJECTORY_SAMPLES - 1
    # Via points are rounded to the micrometre.
    np.testing.assert_allclose(np.hypot(*np.array(arc["via"]).T), radius, atol=1e-6)
    assert result.read["trajectories"] == 1
    assert result.warnings == []  # diameter given, speeds in the file, a clean file
    assert result.roadmap["vehicle"] == {"diameter": 0.5, "v_min": 0.1, "v_max": 2.0}
    assert (arc["v_max"], chord["v_max"]) == (1.2, 2.0)
    roadmap = _load(result)
    # 20 chords of a quarter circle: shorter than the arc by under a thousandth.
    assert roadmap.segments["arc"].length == pytest.approx(math.pi * radius / 2, rel=1e-3)
    assert roadmap.segments["arc"].length < math.pi * radius / 2


def test_a_trajectory_near_its_nodes_is_used(tmp_path: Path) -> None:
    data = _quarter_circle_lif(3.0)
    data["layouts"][0]["nodes"][0]["nodePosition"]["x"] = 3.0 + 0.01  # within 5 cm
    result = import_lif(_write(tmp_path, data), diameter=0.5)
    assert "via" in result.roadmap["segments"][0]
    data["layouts"][0]["nodes"][0]["nodePosition"]["x"] = 3.0 + 0.2
    result = import_lif(_write(tmp_path, data), diameter=0.5)
    assert "via" not in result.roadmap["segments"][0]
    assert result.skipped == {"trajectories not ending at their nodes (edges kept straight)": 1}


def test_bad_trajectory_is_an_input_error(tmp_path: Path) -> None:
    data = _quarter_circle_lif(3.0)
    traj = data["layouts"][0]["edges"][0]["vehicleTypeEdgeProperties"][0]["trajectory"]
    traj["knotVector"] = [0, 0, 1, 1]
    with pytest.raises(InputError) as exc:
        import_lif(_write(tmp_path, data))
    [(location, message)] = _problems(exc)
    assert location == "layouts[0].edges[0].vehicleTypeEdgeProperties[0].trajectory"
    assert "'arc'" in message and "knot vector has 4 values" in message


def test_bad_references_are_one_problem_each(tmp_path: Path) -> None:
    data = _lif(
        [_node("A", 0, 0), _node("B", 4, 0), {"nodeId": "C", "vehicleTypeNodeProperties": []}],
        [
            _edge("e0", "A", "B"),
            _edge("e1", "A", "Z"),
            _edge("e2", "Y", "B"),
            _edge("e3", "B", "C"),
        ],
    )
    with pytest.raises(InputError) as exc:
        import_lif(_write(tmp_path, data))
    assert _problems(exc) == [
        ("layouts[0].nodes[2].nodePosition", "node 'C' has no position; it needs x and y [m]"),
        (
            "layouts[0].edges[1].endNodeId",
            "edge 'e1' names node 'Z', which is not a node of the file",
        ),
        (
            "layouts[0].edges[2].startNodeId",
            "edge 'e2' names node 'Y', which is not a node of the file",
        ),
    ]
    assert all(p.source == str(tmp_path / "layout.json") for p in exc.value.problems)


def test_bad_node_and_edge_ids_are_one_problem_each(tmp_path: Path) -> None:
    data = _lif(
        [_node("A", 0, 0), _node("A", 1, 0), 5, {"nodeId": ""}, _node("B", 4, 0)],
        [3, {"edgeId": 1}, _edge("e0", "A", "B"), _edge("e0", "B", "A")],
    )
    with pytest.raises(InputError) as exc:
        import_lif(_write(tmp_path, data))
    assert _problems(exc) == [
        ("layouts[0].nodes[1].nodeId", "node id 'A' is given twice"),
        ("layouts[0].nodes[2]", "a node must be a JSON object"),
        ("layouts[0].nodes[3].nodeId", "every node needs a `nodeId` string"),
        ("layouts[0].edges[0]", "an edge must be a JSON object"),
        ("layouts[0].edges[1].edgeId", "every edge needs an `edgeId` string"),
        ("layouts[0].edges[3].edgeId", "edge id 'e0' is given twice"),
    ]


def test_edges_between_layouts(tmp_path: Path) -> None:
    """LIF lets an edge end in another layout (a level change); it must start in its own."""
    data = _lif(
        [_node("A", 0, 0), _node("B", 4, 0)], [_edge("e0", "A", "B"), _edge("up", "B", "U")]
    )
    upper = copy.deepcopy(data["layouts"][0])
    upper.update(
        layoutId="L2",
        nodes=[_node("U", 4, 0), _node("V", 4, 3)],
        edges=[_edge("down", "U", "B"), _edge("uv", "U", "V")],
    )
    data["layouts"].append(upper)
    for layout, kept in (("L1", ["e0"]), ("L2", ["uv"])):
        result = import_lif(_write(tmp_path, data), layout=layout, diameter=1.0)
        assert [s["id"] for s in result.roadmap["segments"]] == kept
        assert result.skipped == {"edges to another layout": 1}
        assert result.read["layouts"] == 2
        _load(result)
    upper["edges"] = [_edge("down", "B", "U")]
    with pytest.raises(InputError) as exc:
        import_lif(_write(tmp_path, data), layout="L2")
    [(location, message)] = _problems(exc)
    assert location == "layouts[1].edges[0].startNodeId"
    assert "another layout" in message


@pytest.mark.parametrize(
    ("data", "complaint"),
    [
        ({"metaInformation": {}}, "`layouts` is missing"),
        ({"metaInformation": {}, "layouts": []}, "`layouts` is empty"),
        ({"metaInformation": {}, "layouts": {"L1": {}}}, "`layouts` must be a list"),
        ([1, 2], "not a LIF file"),
    ],
)
def test_no_layouts(tmp_path: Path, data: Any, complaint: str) -> None:
    with pytest.raises(InputError) as exc:
        import_lif(_write(tmp_path, data))
    [(_, message)] = _problems(exc)
    assert complaint in message


def test_not_json(tmp_path: Path) -> None:
    path = tmp_path / "layout.json"
    path.write_text("<lif>not json</lif>\n", encoding="utf-8")
    with pytest.raises(InputError) as exc:
        import_lif(path)
    [(location, message)] = _problems(exc)
    assert location == "line 1 column 1" and message.startswith("not valid JSON")
    # A file named otherwise is read as YAML or JSON; text that is neither a LIF is refused.
    other = tmp_path / "layout.lif"
    other.write_text("just some words\n", encoding="utf-8")
    with pytest.raises(InputError, match="not a LIF file"):
        import_lif(other)
    with pytest.raises(InputError, match="no such file"):
        import_lif(tmp_path / "missing.json")
    dup = tmp_path / "dup.json"
    dup.write_text('{"layouts": [], "layouts": []}', encoding="utf-8")
    with pytest.raises(InputError, match="duplicate key 'layouts'"):
        import_lif(dup)


def _two_types() -> dict[str, Any]:
    return _lif(
        [_node("A", 0, 0, "T1", "T2"), _node("B", 4, 0, "T1", "T2"), _node("C", 4, 3, "T1")],
        [
            _edge("ab", "A", "B", _prop("T1", maxSpeed=1.5), _prop("T2", maxSpeed=0.8)),
            _edge("ba", "B", "A", _prop("T2", maxSpeed=0.6)),
            _edge("bc", "B", "C", _prop("T1", maxSpeed=2.0), _prop("T2", maxSpeed=2.0)),
        ],
    )


def test_vehicle_types(tmp_path: Path) -> None:
    path = _write(tmp_path, _two_types())
    first = import_lif(path, diameter=0.8)
    assert [s["id"] for s in first.roadmap["segments"]] == ["ab", "bc"]
    assert first.skipped == {"edges not for vehicle type T1": 1}
    assert first.read["vehicle types"] == 2
    assert any(
        "2 vehicle types ('T1', 'T2')" in w and "--vehicle-type" in w for w in first.warnings
    )
    assert first.roadmap["vehicle"]["v_max"] == 2.0
    # T2 may not use node C, so neither the node nor the edge to it.
    second = import_lif(path, vehicle_type="T2", diameter=0.8)
    assert [s["id"] for s in second.roadmap["segments"]] == ["ab", "ba"]
    assert [n["id"] for n in second.roadmap["nodes"]] == ["A", "B"]
    assert second.skipped == {
        "nodes not for vehicle type T2": 1,
        "edges through nodes not for vehicle type T2": 1,
    }
    assert [s["v_max"] for s in second.roadmap["segments"]] == [0.8, 0.6]
    assert second.roadmap["vehicle"] == {"diameter": 0.8, "v_min": 0.08, "v_max": 0.8}
    assert second.warnings == []
    _load(second)
    with pytest.raises(InputError) as exc:
        import_lif(path, vehicle_type="T3")
    [(location, message)] = _problems(exc)
    assert location == "layouts[0].edges" and "'T3'" in message and "'T1', 'T2'" in message


def test_speed_bounds(tmp_path: Path) -> None:
    path = _write(tmp_path, _two_types())
    given = import_lif(path, diameter=1.0, v_min=0.3, v_max=1.0)
    assert given.roadmap["vehicle"] == {"diameter": 1.0, "v_min": 0.3, "v_max": 1.0}
    with pytest.raises(
        InputError,
        match=r"v_min 0.5 m/s \(option v_min\) must be below v_max 0.5 m/s \(option v_max\)",
    ):
        import_lif(path, v_min=0.5, v_max=0.5)
    with pytest.raises(
        InputError,
        match=r"v_min 3 m/s \(option v_min\) must be below v_max 2 m/s \(the largest edge maxSpeed\)",
    ):
        import_lif(path, v_min=3.0)
    with pytest.raises(InputError, match="option diameter must be a positive finite number"):
        import_lif(path, diameter=0.0)
    # A given v_min above an edge's limit: the edge stays, with a warning.
    slow = import_lif(path, vehicle_type="T2", diameter=1.0, v_min=0.7)
    assert any("'ba'" in w and "v_min 0.7" in w for w in slow.warnings)
    # A default v_min stays below the slowest edge.
    data = _two_types()
    data["layouts"][0]["edges"][0]["vehicleTypeEdgeProperties"][0]["maxSpeed"] = 0.05
    crawl = import_lif(_write(tmp_path, data), diameter=1.0)
    assert crawl.roadmap["vehicle"]["v_min"] == 0.025
    _load(crawl)


def test_edges_left_out(tmp_path: Path) -> None:
    data = _lif(
        [_node("A", 0, 0), _node("B", 4, 0), _node("A2", 0, 0)],
        [
            _edge("ab", "A", "B"),
            _edge("zero", "A", "A2"),
            _edge("stopped", "B", "A", _prop(maxSpeed=0)),
            _edge("closed", "B", "A", _prop(loadRestriction={"loaded": False, "unloaded": False})),
        ],
    )
    result = import_lif(_write(tmp_path, data), diameter=1.0)
    assert [s["id"] for s in result.roadmap["segments"]] == ["ab"]
    assert result.skipped == {
        "edges of zero length": 1,
        "edges with maxSpeed 0": 1,
        "edges closed to loaded and unloaded vehicles": 1,
    }
    _load(result)
    data["layouts"][0]["edges"] = data["layouts"][0]["edges"][1:]
    with pytest.raises(InputError, match="no edge of layout 'L1' can be used by vehicle type 'T1'"):
        import_lif(_write(tmp_path, data))


# --- hypothesis: damaged files ---------------------------------------------------------------

_JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 5) | st.floats(-10, 10) | st.text(max_size=3),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=3), inner, max_size=3)
    ),
    max_leaves=6,
)


def _paths(data: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(data, dict):
        for key, value in data.items():
            out += _paths(value, (*prefix, key))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            out += _paths(value, (*prefix, i))
    return out


@settings(max_examples=examples(300))
@given(st.data())
def test_damaged_files_raise_input_errors_or_import(data: st.DataObject) -> None:
    """Whatever is broken in a LIF file, the importer says so or writes a valid roadmap."""
    doc = _quarter_circle_lif(2.0)
    for _ in range(data.draw(st.integers(1, 3))):
        paths = _paths(doc)[1:]
        if not paths:
            break
        path = data.draw(st.sampled_from(paths))
        target = doc
        for key in path[:-1]:
            target = target[key]
        if data.draw(st.booleans()) and isinstance(target, dict):
            del target[path[-1]]
        else:
            target[path[-1]] = data.draw(_JSON)
    try:
        result = lif_to_roadmap(Document(doc, "<damaged>"), diameter=1.0)
    except InputError as exc:
        assert all(p.source == "<damaged>" and p.message for p in exc.problems)
        return
    load_roadmap(Document(result.roadmap, "<import>"))


def test_an_end_knot_repeated_beyond_degree_plus_one_ends_at_the_left_limit() -> None:
    """The last knot span is empty: the end point is the limit of the last non-empty one."""
    knots = [0, 0, 0, 0, 1, 2, 2, 2, 3, 3, 4, 4, 4, 4, 4]
    ctrl = np.array([[i, (-1) ** i] for i in range(11)], dtype=float)
    weights = np.linspace(0.5, 2.0, 11)
    end = nurbs_points(3, knots, ctrl, weights, [4.0])
    near = nurbs_points(3, knots, ctrl, weights, [4.0 - 1e-9])
    assert np.all(np.isfinite(end))
    np.testing.assert_allclose(end, near, atol=1e-6)
    curve = sample_nurbs(3, knots, ctrl, weights)
    np.testing.assert_allclose(curve[-1], end[0])
