"""VDA 5050 orders from a result, as a master control sends them (docs/format.md section 8).

- :mod:`~agvcoord.io.vda5050.orders`: an AGV's path as the nodes and edges of its order,
  the order (update) that releases it up to a node, and the sequence rules of an order;
- :mod:`~agvcoord.io.vda5050.release`: when each stretch is released (all at once, or by
  conflict zones), the timeline of messages, :func:`~agvcoord.io.vda5050.release.export_vda5050`;
- :mod:`~agvcoord.io.vda5050.session`: header ids and running orders across exports;
- :mod:`~agvcoord.io.vda5050.fleet`: who each AGV is (manufacturer, serial number, version,
  map).

Where an order starts: at the start node of the AGV's first segment. An AGV that is
``offset`` metres along that segment has left its start node, which is then its VDA 5050
``lastNodeId``: VDA 5050 lets an AGV accept an order whose first node is its last node while
it drives the edge after it, so no node is made up where the AGV stands. The cut nodes of
segments the import split (``T@x``, the ends of pieces ``S#1, S#2, ...``) are real roadmap
nodes with positions and stay nodes of the order: intermediate nodes the vehicle's map must
know. A plant whose map has only its own points exports with ``merge_pieces``: the pieces of
one layout segment become one edge with the layout's id, at the lowest speed of its pieces.

What an order cannot say: VDA 5050 gives an edge a *maximum* speed (here the solver's speed
rounded down to mm/s), not a timetable. The schedule is collision-free only if every AGV
starts at time 0 and drives each edge at that speed, which the AGV's own acceleration and
control may not do exactly; merged pieces are driven at the lowest speed of the pieces, later
than planned.
"""
