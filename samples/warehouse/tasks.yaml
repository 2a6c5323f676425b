# Tasks for samples/warehouse: 20 AGVs at the lanes' ends, 12 stations beside the racks,
# 30 pick-and-drop tasks. `agvcoord simulate samples/warehouse/roadmap.yaml THIS`.
roadmap: roadmap.yaml
stations: [J11J12N5, J12J13N5, J13J12N5, J12J11N5, J31J32N5, J32J33N5, J33J32N5, J32J31N5, J11J21N5, J21J31N5, J13J23N5, J23J33N5]
agvs:
  - {id: agv-1, start: J11J12N2}
  - {id: agv-2, start: J11J21N2}
  - {id: agv-3, start: J11J21N9}
  - {id: agv-4, start: J12J11N2}
  - {id: agv-5, start: J12J13N2}
  - {id: agv-6, start: J12J22N2}
  - {id: agv-7, start: J12J22N9}
  - {id: agv-8, start: J13J12N2}
  - {id: agv-9, start: J13J23N2}
  - {id: agv-10, start: J13J23N9}
  - {id: agv-11, start: J21J11N2}
  - {id: agv-12, start: J21J11N9}
  - {id: agv-13, start: J21J22N2}
  - {id: agv-14, start: J21J31N2}
  - {id: agv-15, start: J21J31N9}
  - {id: agv-16, start: J22J12N2}
  - {id: agv-17, start: J22J12N9}
  - {id: agv-18, start: J22J21N2}
  - {id: agv-19, start: J22J23N2}
  - {id: agv-20, start: J22J32N2}
tasks:
  - {id: task-1, pick: J21J31N5, drop: J12J13N5}
  - {id: task-2, pick: J32J31N5, drop: J31J32N5}
  - {id: task-3, pick: J11J12N5, drop: J23J33N5}
  - {id: task-4, pick: J13J12N5, drop: J13J23N5}
  - {id: task-5, pick: J21J31N5, drop: J32J31N5}
  - {id: task-6, pick: J23J33N5, drop: J32J33N5}
  - {id: task-7, pick: J32J33N5, drop: J11J12N5}
  - {id: task-8, pick: J31J32N5, drop: J32J31N5}
  - {id: task-9, pick: J12J11N5, drop: J33J32N5}
  - {id: task-10, pick: J11J21N5, drop: J23J33N5}
  - {id: task-11, pick: J13J23N5, drop: J12J13N5}
  - {id: task-12, pick: J12J11N5, drop: J21J31N5}
  - {id: task-13, pick: J11J21N5, drop: J31J32N5}
  - {id: task-14, pick: J13J23N5, drop: J21J31N5}
  - {id: task-15, pick: J13J23N5, drop: J12J13N5}
  - {id: task-16, pick: J33J32N5, drop: J32J33N5}
  - {id: task-17, pick: J12J13N5, drop: J32J33N5}
  - {id: task-18, pick: J33J32N5, drop: J31J32N5}
  - {id: task-19, pick: J32J31N5, drop: J12J13N5}
  - {id: task-20, pick: J12J11N5, drop: J13J23N5}
  - {id: task-21, pick: J31J32N5, drop: J12J13N5}
  - {id: task-22, pick: J11J12N5, drop: J21J31N5}
  - {id: task-23, pick: J12J11N5, drop: J13J23N5}
  - {id: task-24, pick: J32J33N5, drop: J32J31N5}
  - {id: task-25, pick: J12J11N5, drop: J11J21N5}
  - {id: task-26, pick: J21J31N5, drop: J13J23N5}
  - {id: task-27, pick: J23J33N5, drop: J11J21N5}
  - {id: task-28, pick: J11J12N5, drop: J13J23N5}
  - {id: task-29, pick: J32J33N5, drop: J12J11N5}
  - {id: task-30, pick: J21J31N5, drop: J33J32N5}
