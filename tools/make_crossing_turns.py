"""Write samples/crossing-turns/roadmap.yaml: a four-way crossing with turning lanes.

Usage: python tools/make_crossing_turns.py

Each arm has an inbound and an outbound one-way lane (right-hand traffic, 1.5 m off the
axis), 20 m long in 2 m segments, so that several AGVs can queue on one approach. At the
box (|x|, |y| <= 4) every inbound lane goes straight (three segments), turns right (a quarter
circle of radius 2.5) or left (radius 5.5, crossing the opposite traffic). The arms are the
same up to rotation by 90 degrees.
"""

from __future__ import annotations

import math
from pathlib import Path

TARGET = Path(__file__).resolve().parent.parent / "samples" / "crossing-turns" / "roadmap.yaml"
ARMS = ["w", "s", "e", "n"]  # where the inbound lane comes from; each the previous rotated
REACH, BOX, OFFSET, STEP = 20.0, 4.0, 1.5, 2.0


def rotate(p: tuple[float, float], quarter: int) -> tuple[float, float]:
    x, y = p
    for _ in range(quarter % 4):
        x, y = -y, x
    return (round(x, 6) + 0.0, round(y, 6) + 0.0)


def arc(center: tuple[float, float], radius: float, a0: float, a1: float, pieces: int) -> list[tuple[float, float]]:
    return [
        (center[0] + radius * math.cos(a0 + (a1 - a0) * k / pieces), center[1] + radius * math.sin(a0 + (a1 - a0) * k / pieces))
        for k in range(pieces + 1)
    ]


def main() -> None:
    nodes: dict[tuple[float, float], str] = {}
    segments: list[str] = []

    def node(p: tuple[float, float], name: str) -> str:
        return nodes.setdefault(p, name)

    def seg(sid: str, pts: list[tuple[float, float]], quarter: int, names: tuple[str, str]) -> None:
        rp = [rotate(p, quarter) for p in pts]
        a, b = node(rp[0], names[0]), node(rp[-1], names[1])
        via = ", ".join(f"[{x:.4f}, {y:.4f}]" for x, y in rp[1:-1])
        extra = f", via: [{via}]" if via else ""
        segments.append(f"  - {{id: {sid}, from: {a}, to: {b}{extra}}}")

    steps = int((REACH - BOX) / STEP)
    for q, arm in enumerate(ARMS):
        # Inbound, coming from the west in the unrotated frame: y = -OFFSET, x from -REACH to -BOX.
        xs = [-REACH + STEP * k for k in range(steps + 1)]
        for k in range(steps):
            seg(f"{arm}_in{k + 1}", [(xs[k], -OFFSET), (xs[k + 1], -OFFSET)], q, (f"{arm.upper()}I{k}", f"{arm.upper()}I{k + 1}"))
        entry = f"{arm.upper()}I{steps}"
        # Straight through the box, in three pieces.
        cuts = [-BOX, -1.0, 1.0, BOX]
        for k in range(3):
            seg(f"{arm}_straight{k + 1}", [(cuts[k], -OFFSET), (cuts[k + 1], -OFFSET)], q, (entry if k == 0 else f"{arm.upper()}S{k}", f"{arm.upper()}S{k + 1}"))
        # Right turn: quarter circle around (-BOX, -BOX), radius BOX - OFFSET, one segment.
        right = arc((-BOX, -BOX), BOX - OFFSET, math.pi / 2, 0.0, 6)
        seg(f"{arm}_right", right, q, (entry, f"{arm.upper()}R"))
        # Left turn: quarter circle around (-BOX, BOX), radius BOX + OFFSET, two segments.
        left = arc((-BOX, BOX), BOX + OFFSET, -math.pi / 2, 0.0, 8)
        seg(f"{arm}_left1", left[:5], q, (entry, f"{arm.upper()}L1"))
        seg(f"{arm}_left2", left[4:], q, (f"{arm.upper()}L1", f"{arm.upper()}L2"))
    for q, arm in enumerate(ARMS):
        # Outbound towards the east in the unrotated frame: y = -OFFSET, x from BOX to REACH.
        xs = [BOX + STEP * k for k in range(steps + 1)]
        for k in range(steps):
            seg(f"{arm}_out{k + 1}", [(xs[k], -OFFSET), (xs[k + 1], -OFFSET)], (q + 2) % 4, (f"{arm.upper()}O{k}", f"{arm.upper()}O{k + 1}"))
    lines = [
        "# Four-way crossing with turning lanes, written by tools/make_crossing_turns.py.",
        "# Inbound lanes <arm>_in1..8 (2 m each), through the box straight (three segments),",
        "# right (one) or left (two); outbound lanes <arm>_out1..8. Arms: w, s, e, n.",
        "name: crossing-turns",
        "vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}",
        "nodes:",
    ]
    lines += [f"  - {{id: {name}, x: {x:.4f}, y: {y:.4f}}}" for (x, y), name in nodes.items()]
    lines.append("segments:")
    lines += segments
    TARGET.parent.mkdir(parents=True, exist_ok=True)
    TARGET.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {TARGET}: {len(nodes)} nodes, {len(segments)} segments")


if __name__ == "__main__":
    main()
