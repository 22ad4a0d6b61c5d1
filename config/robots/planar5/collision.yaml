# SSV collision model of the 5-DoF planar manipulator (paper §3.2): one capsule per 0.3 m link.
# Schema: model/include/overstep/model/collision_model.hpp. Coordinates in each link's frame [m].
# The links are 0.3 m long along their local z; the capsules stop 2 cm short of each joint.
activation_distance: 0.1
links:
  link1:
    - {type: line, points: [[0, 0, 0.02], [0, 0, 0.28]], radius: 0.04}
  link2:
    - {type: line, points: [[0, 0, 0.02], [0, 0, 0.28]], radius: 0.04}
  link3:
    - {type: line, points: [[0, 0, 0.02], [0, 0, 0.28]], radius: 0.04}
  link4:
    - {type: line, points: [[0, 0, 0.02], [0, 0, 0.28]], radius: 0.04}
  link5:
    - {type: line, points: [[0, 0, 0.02], [0, 0, 0.28]], radius: 0.04}
# Every pair of non-adjacent links: (1,3) (1,4) (1,5) (2,4) (2,5) (3,5). Same-link and adjacent
# combinations produced by the groups are dropped by the loader.
self_pairs:
  - {name: non-adjacent, a: [link1, link2, link3], b: [link3, link4, link5]}
