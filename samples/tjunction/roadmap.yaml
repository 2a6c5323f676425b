# T-junction: a main road of two one-way lanes (eastbound at y = -1.5, westbound at
# y = +1.5) and a stem to the south (northbound at x = +1.5, southbound at x = -1.5).
# Turns are polylines; left turns cross the opposite lane.
name: tjunction
vehicle: {diameter: 1.0, v_min: 0.2, v_max: 1.5}
nodes:
  - {id: EA0, x: -12.0, y: -1.5}
  - {id: EA1, x: -4.0, y: -1.5}
  - {id: EA2, x: 4.0, y: -1.5}
  - {id: EA3, x: 12.0, y: -1.5}
  - {id: WB0, x: 12.0, y: 1.5}
  - {id: WB1, x: 4.0, y: 1.5}
  - {id: WB2, x: -4.0, y: 1.5}
  - {id: WB3, x: -12.0, y: 1.5}
  - {id: NB0, x: 1.5, y: -12.0}
  - {id: NB1, x: 1.5, y: -4.0}
  - {id: SB1, x: -1.5, y: -4.0}
  - {id: SB0, x: -1.5, y: -12.0}
segments:
  # main road, eastbound
  - {id: ea1, from: EA0, to: EA1}
  - {id: ea2, from: EA1, to: EA2}
  - {id: ea3, from: EA2, to: EA3}
  # main road, westbound
  - {id: wb1, from: WB0, to: WB1}
  - {id: wb2, from: WB1, to: WB2}
  - {id: wb3, from: WB2, to: WB3}
  # stem, northbound, and its turns
  - {id: nb1, from: NB0, to: NB1}
  - {id: nb_right, from: NB1, to: EA2, via: [[1.5, -2.5], [2.5, -1.5]]}
  - {id: nb_left, from: NB1, to: WB2, via: [[1.5, 0.0], [0.0, 1.5]], v_max: 1.0}
  # turns into the stem, and the stem southbound
  - {id: ea_right, from: EA1, to: SB1, via: [[-2.5, -1.5], [-1.5, -2.5]]}
  - {id: wb_left, from: WB1, to: SB1, via: [[0.0, 1.5], [-1.5, 0.0]], v_max: 1.0}
  - {id: sb1, from: SB1, to: SB0}
