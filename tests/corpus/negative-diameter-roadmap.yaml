vehicle: {diameter: -1.0, v_min: 0.2, v_max: 1.5}
nodes:
  - {id: A, x: 0, y: 0}
  - {id: B, x: 5, y: 0}
segments:
  - {id: s, from: A, to: B}
