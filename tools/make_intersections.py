"""Write the intersection samples of the study, each samples/<name>/roadmap.yaml.

Usage: python tools/make_intersections.py

Four junctions of increasing complexity, shaped like warehouse junctions, all with one-way
lanes (right-hand traffic) and 20 m approaches in 2 m segments so that several AGVs can queue
on one approach:

- plain-crossing: four arms, straight through only.
- crossing-turns: four arms, straight, right (quarter circle, radius 2.5) and left (radius
  5.5, across the opposite traffic).
- t-junction: three arms (west, east, south); every movement that does not lead north, so
  the stem merges into and diverges from the main road.
- double-lane: four arms of two lanes each way, straight through.

Each arm is the first rotated by a multiple of 90 degrees.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent / "samples"
ARMS = ["w", "s", "e", "n"]  # where an inbound lane comes from; each the previous rotated
REACH, STEP = 20.0, 2.0


def rotate(p: tuple[float, float], quarter: int) -> tuple[float, float]:
    x, y = p
    for _ in range(quarter % 4):
        x, y = -y, x
    return (round(x, 6) + 0.0, round(y, 6) + 0.0)


def arc(
    center: tuple[float, float], radius: float, a0: float, a1: float, pieces: int
) -> list[tuple[float, float]]:
    return [
        (
            center[0] + radius * math.cos(a0 + (a1 - a0) * k / pieces),
            center[1] + radius * math.sin(a0 + (a1 - a0) * k / pieces),
        )
        for k in range(pieces + 1)
    ]


class Builder:
    def __init__(self) -> None:
        self.nodes: dict[tuple[float, float], str] = {}
        self.segments: list[str] = []
        self.sectors: list[str] = []

    def node(self, p: tuple[float, float], name: str) -> str:
        return self.nodes.setdefault(p, name)

    def seg(
        self, sid: str, pts: list[tuple[float, float]], quarter: int, names: tuple[str, str]
    ) -> None:
        rp = [rotate(p, quarter) for p in pts]
        a, b = self.node(rp[0], names[0]), self.node(rp[-1], names[1])
        via = ", ".join(f"[{x:.4f}, {y:.4f}]" for x, y in rp[1:-1])
        extra = f", via: [{via}]" if via else ""
        self.segments.append(f"  - {{id: {sid}, from: {a}, to: {b}{extra}}}")

    def lane(
        self, prefix: str, y: float, x0: float, x1: float, quarter: int, tag: str
    ) -> tuple[str, str]:
        """A straight lane at height ``y`` from ``x0`` to ``x1`` in 2 m segments."""
        steps = round(abs(x1 - x0) / STEP)
        xs = [x0 + (x1 - x0) * k / steps for k in range(steps + 1)]
        for k in range(steps):
            self.seg(
                f"{prefix}{k + 1}",
                [(xs[k], y), (xs[k + 1], y)],
                quarter,
                (f"{tag}{k}", f"{tag}{k + 1}"),
            )
        return f"{tag}0", f"{tag}{steps}"

    def write(self, name: str, comment: list[str]) -> None:
        lines = [f"# {c}" for c in comment] + [
            f"name: {name}",
            "vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}",
            "nodes:",
        ]
        lines += [f"  - {{id: {n}, x: {x:.4f}, y: {y:.4f}}}" for (x, y), n in self.nodes.items()]
        lines.append("segments:")
        lines += self.segments
        if self.sectors:
            lines.append("sectors:")
            lines += self.sectors
        target = ROOT / name / "roadmap.yaml"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text("\n".join(lines) + "\n", encoding="utf-8")
        print(f"wrote {target}: {len(self.nodes)} nodes, {len(self.segments)} segments")


def single_lane(name: str, arms: list[str], moves: dict[str, set[str]], comment: list[str]) -> None:
    """One lane each way per arm (1.5 m off the axis), box |x|, |y| <= 4, given movements."""
    box, off = 4.0, 1.5
    b = Builder()
    for arm in arms:
        q = ARMS.index(arm)
        b.lane(f"{arm}_in", -off, -REACH, -box, q, f"{arm.upper()}I")
        entry = f"{arm.upper()}I{round((REACH - box) / STEP)}"
        if "straight" in moves[arm]:
            cuts = [-box, -1.0, 1.0, box]
            for k in range(3):
                b.seg(
                    f"{arm}_straight{k + 1}",
                    [(cuts[k], -off), (cuts[k + 1], -off)],
                    q,
                    (entry if k == 0 else f"{arm.upper()}S{k}", f"{arm.upper()}S{k + 1}"),
                )
        if "right" in moves[arm]:
            b.seg(
                f"{arm}_right",
                arc((-box, -box), box - off, math.pi / 2, 0.0, 6),
                q,
                (entry, f"{arm.upper()}R"),
            )
        if "left" in moves[arm]:
            left = arc((-box, box), box + off, -math.pi / 2, 0.0, 8)
            b.seg(f"{arm}_left1", left[:5], q, (entry, f"{arm.upper()}L1"))
            b.seg(f"{arm}_left2", left[4:], q, (f"{arm.upper()}L1", f"{arm.upper()}L2"))
    for arm in arms:
        # The outbound lane towards `arm`: in the frame of the arm opposite, straight on.
        q = (ARMS.index(arm) + 2) % 4
        b.lane(f"{arm}_out", -off, box, REACH, q, f"{arm.upper()}O")
    b.write(name, comment)


def double_lane() -> None:
    box, offs = 6.0, (1.5, 4.0)
    b = Builder()
    for arm in ARMS:
        q = ARMS.index(arm)
        for k, off in enumerate(offs):
            b.lane(f"{arm}{k + 1}_in", -off, -REACH, -box, q, f"{arm.upper()}{k + 1}I")
            entry = f"{arm.upper()}{k + 1}I{round((REACH - box) / STEP)}"
            cuts = [-box, -2.75, 0.0, 2.75, box]
            for m in range(4):
                b.seg(
                    f"{arm}{k + 1}_straight{m + 1}",
                    [(cuts[m], -off), (cuts[m + 1], -off)],
                    q,
                    (
                        entry if m == 0 else f"{arm.upper()}{k + 1}S{m}",
                        f"{arm.upper()}{k + 1}S{m + 1}",
                    ),
                )
            b.lane(
                f"{arm}{k + 1}_out",
                -off,
                box,
                REACH,
                (q + 2) % 4,
                f"{ARMS[(q + 2) % 4].upper()}{k + 1}O",
            )
    b.write(
        "double-lane",
        [
            "Double-lane crossing, written by tools/make_intersections.py: two one-way lanes each",
            "way per arm (1.5 m and 4 m off the axis), straight through a box of 12 m.",
        ],
    )


def main() -> None:
    everything = {"straight", "right", "left"}
    single_lane(
        "plain-crossing",
        ARMS,
        {a: {"straight"} for a in ARMS},
        [
            "Plain four-way crossing, written by tools/make_intersections.py: one-way lanes, straight",
            "through only; inbound <arm>_in1..8, through <arm>_straight1..3, outbound <arm>_out1..8.",
        ],
    )
    single_lane(
        "crossing-turns",
        ARMS,
        {a: everything for a in ARMS},
        [
            "Four-way crossing with turning lanes, written by tools/make_intersections.py.",
            "Inbound lanes <arm>_in1..8 (2 m each), through the box straight (three segments),",
            "right (one) or left (two); outbound lanes <arm>_out1..8. Arms: w, s, e, n.",
        ],
    )
    single_lane(
        "t-junction",
        ["w", "s", "e"],
        {"w": {"straight", "right"}, "s": {"right", "left"}, "e": {"straight", "left"}},
        [
            "T-junction with merge and diverge, written by tools/make_intersections.py: a main road",
            "west-east and a stem to the south; every movement that does not lead north.",
        ],
    )
    double_lane()
    warehouse()


def warehouse() -> None:
    """A warehouse like the paper's Fig. 6: four racks, a 3 x 3 grid of junctions between them.

    Every road is two one-way lanes 3 m apart, so that AGVs meet only at junctions; a junction
    has the movements of the templates above (straight, right, left) for the arms it has.
    """
    xs, ys = (0.0, 30.0, 60.0), (0.0, 24.0, 48.0)
    box, off = 4.0, 1.5
    b = Builder()

    def world(p: tuple[float, float], q: int, c: tuple[float, float]) -> tuple[float, float]:
        x, y = rotate(p, q)
        return (round(x + c[0], 6) + 0.0, round(y + c[1], 6) + 0.0)

    def seg(sid: str, pts: list[tuple[float, float]], names: tuple[str, str]) -> None:
        a, z = b.node(pts[0], names[0]), b.node(pts[-1], names[1])
        via = ", ".join(f"[{x:.4f}, {y:.4f}]" for x, y in pts[1:-1])
        b.segments.append(
            f"  - {{id: {sid}, from: {a}, to: {z}" + (f", via: [{via}]" if via else "") + "}"
        )

    def arms_of(i: int, j: int) -> set[str]:
        arms = set()
        if i > 0:
            arms.add("w")
        if i < 2:
            arms.add("e")
        if j > 0:
            arms.add("s")
        if j < 2:
            arms.add("n")
        return arms

    for i, cx in enumerate(xs):
        for j, cy in enumerate(ys):
            c = (cx, cy)
            jid = f"J{i + 1}{j + 1}"
            arms = arms_of(i, j)
            for arm in arms:
                q = ARMS.index(arm)
                entry = f"{jid}{arm.upper()}I"
                straight, right, left = ARMS[(q + 2) % 4], ARMS[(q + 1) % 4], ARMS[(q + 3) % 4]
                if straight in arms:
                    cuts = [-box, -1.0, 1.0, box]
                    for k in range(3):
                        seg(
                            f"{jid}_{arm}_straight{k + 1}",
                            [world((cuts[k], -off), q, c), world((cuts[k + 1], -off), q, c)],
                            (
                                entry if k == 0 else f"{jid}{arm.upper()}S{k}",
                                f"{jid}{arm.upper()}S{k + 1}"
                                if k < 2
                                else f"{jid}{straight.upper()}O",
                            ),
                        )
                if right in arms:
                    seg(
                        f"{jid}_{arm}_right",
                        [world(p, q, c) for p in arc((-box, -box), box - off, math.pi / 2, 0.0, 6)],
                        (entry, f"{jid}{right.upper()}O"),
                    )
                if left in arms:
                    pts = [
                        world(p, q, c) for p in arc((-box, box), box + off, -math.pi / 2, 0.0, 8)
                    ]
                    seg(f"{jid}_{arm}_left1", pts[:5], (entry, f"{jid}{arm.upper()}L1"))
                    seg(
                        f"{jid}_{arm}_left2",
                        pts[4:],
                        (f"{jid}{arm.upper()}L1", f"{jid}{left.upper()}O"),
                    )
    # Lanes between neighbouring junctions, in 2 m segments, named after their two junctions.
    for i in range(3):
        for j in range(3):
            for di, dj in ((1, 0), (0, 1)):
                if i + di > 2 or j + dj > 2:
                    continue
                a, z = (xs[i], ys[j]), (xs[i + di], ys[j + dj])
                ida, idz = f"J{i + 1}{j + 1}", f"J{i + 1 + di}{j + 1 + dj}"
                for src, dst, sa, sz in ((a, z, ida, idz), (z, a, idz, ida)):
                    dx, dy = np.sign(dst[0] - src[0]), np.sign(dst[1] - src[1])
                    nx, ny = dy, -dx  # right-hand side of the direction of travel
                    p0 = (src[0] + dx * box + nx * off, src[1] + dy * box + ny * off)
                    p1 = (dst[0] - dx * box + nx * off, dst[1] - dy * box + ny * off)
                    length = abs(p1[0] - p0[0]) + abs(p1[1] - p0[1])
                    steps = round(length / STEP)
                    pts = [
                        (
                            round(p0[0] + (p1[0] - p0[0]) * k / steps, 6) + 0.0,
                            round(p0[1] + (p1[1] - p0[1]) * k / steps, 6) + 0.0,
                        )
                        for k in range(steps + 1)
                    ]
                    for k in range(steps):
                        seg(
                            f"{sa}{sz}_{k + 1}",
                            [pts[k], pts[k + 1]],
                            (f"{sa}{sz}N{k}", f"{sa}{sz}N{k + 1}"),
                        )
    # Nine sectors, one around each junction: every segment joins the junction nearest to
    # its midpoint, so the lanes between two junctions are cut halfway.
    coords = {v: k for k, v in b.nodes.items()}
    cells: dict[str, list[str]] = {}
    for line in b.segments:
        sid = line.split("id: ")[1].split(",")[0]
        a = coords[line.split("from: ")[1].split(",")[0]]
        z = coords[line.split("to: ")[1].split(",")[0].rstrip("}")]
        mx, my = (a[0] + z[0]) / 2, (a[1] + z[1]) / 2
        i = min(range(3), key=lambda k: abs(xs[k] - mx))
        j = min(range(3), key=lambda k: abs(ys[k] - my))
        cells.setdefault(f"S{i + 1}{j + 1}", []).append(sid)
    b.sectors = [
        f"  - {{id: {name}, segments: [{', '.join(ids)}]}}" for name, ids in sorted(cells.items())
    ]
    b.write(
        "warehouse",
        [
            "A warehouse like the paper's Fig. 6, written by tools/make_intersections.py: four racks",
            "between a 3 x 3 grid of junctions J11..J33 (x 0, 30, 60 m; y 0, 24, 48 m), every road two",
            "one-way lanes 3 m apart in 2 m segments <from><to>_<k>, junction movements",
            "J<ij>_<arm>_straight1..3, _right, _left1..2; nine sectors S11..S33, one per junction",
            "(the corner ones hold no intersection area: their two turns do not meet).",
        ],
    )


if __name__ == "__main__":
    main()
