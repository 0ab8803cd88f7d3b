name: campus-crowd-1
rate_hz: 10.0
description: 'mobile robot on a busy campus walkway: pedestrians and groups walking
  with it, towards it and across at 1-4 m, a group walking along at its speed, cyclists,
  cars on the road, some parked (semvo simulate, scenario campus-crowd, seed 1)'
classes:
- id: 0
  name: road
  color: [128, 64, 128]
  dynamic: false
- id: 1
  name: sidewalk
  color: [244, 35, 232]
  dynamic: false
- id: 2
  name: crosswalk
  color: [200, 128, 128]
  dynamic: false
- id: 3
  name: curb
  color: [196, 196, 196]
  dynamic: false
- id: 4
  name: lane_marking
  color: [255, 255, 255]
  dynamic: false
- id: 5
  name: terrain
  color: [152, 251, 152]
  dynamic: false
- id: 6
  name: building
  color: [70, 70, 70]
  dynamic: false
- id: 7
  name: wall
  color: [102, 102, 156]
  dynamic: false
- id: 8
  name: fence
  color: [190, 153, 153]
  dynamic: false
- id: 9
  name: vegetation
  color: [107, 142, 35]
  dynamic: false
- id: 10
  name: pole
  color: [153, 153, 153]
  dynamic: false
- id: 11
  name: traffic_sign
  color: [220, 220, 0]
  dynamic: false
- id: 12
  name: car
  color: [0, 0, 142]
  dynamic: true
- id: 13
  name: person
  color: [220, 20, 60]
  dynamic: true
- id: 14
  name: rider
  color: [255, 0, 0]
  dynamic: true
- id: 15
  name: bicycle
  color: [119, 11, 32]
  dynamic: true
- id: 16
  name: sky
  color: [70, 130, 180]
  dynamic: false
