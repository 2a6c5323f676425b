roadmap: ../../samples/crossing-4way/roadmap.yaml
vehicles:
  - {id: a, path: [e1], offset: 0.0, v_max: .inf}
