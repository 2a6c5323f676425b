# Merge: a branch lane joins a main lane at node J; both continue on one lane.
# The two sectors are given here: the merge with its approaches, and the lane beyond it.
name: merge
vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}
nodes:
  - {id: M0, x: -12.0, y: 0.0}
  - {id: M1, x: -4.0, y: 0.0}
  - {id: J, x: 0.0, y: 0.0}
  - {id: X1, x: 4.0, y: 0.0}
  - {id: X2, x: 6.0, y: 0.0}
  - {id: X3, x: 16.0, y: 0.0}
  - {id: B0, x: -12.0, y: -8.0}
  - {id: B1, x: -6.0, y: -4.0}
segments:
  - {id: m1, from: M0, to: M1}
  - {id: m2, from: M1, to: J}
  - {id: b1, from: B0, to: B1}
  - {id: b2, from: B1, to: J, v_max: 1.2}
  - {id: x1, from: J, to: X1}
  - {id: x2, from: X1, to: X2}
  - {id: x3, from: X2, to: X3}
sectors:
  - {id: merge, segments: [m1, m2, b1, b2, x1, x2]}
  - {id: exit, segments: [x3]}
