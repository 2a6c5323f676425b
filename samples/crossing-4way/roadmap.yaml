# Four-way crossing of four one-way lanes (right-hand traffic), lanes 3 m apart.
# Each lane: an approach, three segments through the crossing, an exit. The middle
# segment of each lane comes within delta of both crossing lanes, so an AGV blocks two
# crossing points at once: the naive first-come order can be cyclic (four-cyclic.json).
name: crossing-4way
vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}
nodes:
  - {id: E0, x: -12.0, y: -1.5}
  - {id: E1, x: -4.0, y: -1.5}
  - {id: E2, x: -1.0, y: -1.5}
  - {id: E3, x: 1.0, y: -1.5}
  - {id: E4, x: 4.0, y: -1.5}
  - {id: E5, x: 12.0, y: -1.5}
  - {id: N0, x: 1.5, y: -12.0}
  - {id: N1, x: 1.5, y: -4.0}
  - {id: N2, x: 1.5, y: -1.0}
  - {id: N3, x: 1.5, y: 1.0}
  - {id: N4, x: 1.5, y: 4.0}
  - {id: N5, x: 1.5, y: 12.0}
  - {id: W0, x: 12.0, y: 1.5}
  - {id: W1, x: 4.0, y: 1.5}
  - {id: W2, x: 1.0, y: 1.5}
  - {id: W3, x: -1.0, y: 1.5}
  - {id: W4, x: -4.0, y: 1.5}
  - {id: W5, x: -12.0, y: 1.5}
  - {id: S0, x: -1.5, y: 12.0}
  - {id: S1, x: -1.5, y: 4.0}
  - {id: S2, x: -1.5, y: 1.0}
  - {id: S3, x: -1.5, y: -1.0}
  - {id: S4, x: -1.5, y: -4.0}
  - {id: S5, x: -1.5, y: -12.0}
segments:
  - {id: e1, from: E0, to: E1}
  - {id: e2, from: E1, to: E2}
  - {id: e3, from: E2, to: E3}
  - {id: e4, from: E3, to: E4}
  - {id: e5, from: E4, to: E5}
  - {id: n1, from: N0, to: N1}
  - {id: n2, from: N1, to: N2}
  - {id: n3, from: N2, to: N3}
  - {id: n4, from: N3, to: N4}
  - {id: n5, from: N4, to: N5}
  - {id: w1, from: W0, to: W1}
  - {id: w2, from: W1, to: W2}
  - {id: w3, from: W2, to: W3}
  - {id: w4, from: W3, to: W4}
  - {id: w5, from: W4, to: W5}
  - {id: s1, from: S0, to: S1}
  - {id: s2, from: S1, to: S2}
  - {id: s3, from: S2, to: S3}
  - {id: s4, from: S3, to: S4}
  - {id: s5, from: S4, to: S5}
