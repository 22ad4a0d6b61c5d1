# SSV collision model of the Lola-like humanoid (lola.urdf). Schema and semantics:
# model/include/overstep/model/collision_model.hpp. Coordinates are in each link's own frame [m]
# (the frame of the joint that moves the link; see lola.urdf and README.md for the link names).
#
# Sizes: thigh and shank 0.44 m, upper arm 0.30 m, forearm + hand 0.28 m, hips at y = ±0.09,
# shoulders at y = ±0.24, soles 0.10 m below the ankle axis. Each foot is a 0.26 m long sole:
# the heel plate (two triangle SSVs, x = −0.08 … 0.13 incl. radius) plus the toe segment (a line SSV
# across the toe, reaching x = 0.18). Radii are chosen so that the volumes never under-approximate
# the links' outer shells and so that the comfort pose is collision free (tests check both).
activation_distance: 0.1
links:
  pelvis:
    - {type: line, points: [[0, -0.09, 0.0], [0, 0.09, 0.0]], radius: 0.10}
  torso:
    # A 0.16 m wide, 0.34 m tall plate swept by 0.10 m: chest and belly (0.36 x 0.20 x 0.54 m box).
    - {type: triangle, points: [[0, -0.08, 0.02], [0, 0.08, 0.02], [0, 0.08, 0.36]], radius: 0.10}
    - {type: triangle, points: [[0, -0.08, 0.02], [0, 0.08, 0.36], [0, -0.08, 0.36]], radius: 0.10}
  head:
    - {type: point, points: [[0.03, 0, 0.07]], radius: 0.12}
  l_upper_arm:
    - {type: line, points: [[0, 0, -0.04], [0, 0, -0.28]], radius: 0.045}
  l_forearm:
    - {type: line, points: [[0, 0, -0.02], [0, 0, -0.27]], radius: 0.045}
  r_upper_arm:
    - {type: line, points: [[0, 0, -0.04], [0, 0, -0.28]], radius: 0.045}
  r_forearm:
    - {type: line, points: [[0, 0, -0.02], [0, 0, -0.27]], radius: 0.045}
  l_thigh:
    - {type: line, points: [[0, 0, -0.05], [0, 0, -0.39]], radius: 0.065}
  l_shank:
    - {type: line, points: [[0, 0, -0.03], [0, 0, -0.38]], radius: 0.055}
  l_foot:
    - {type: triangle, points: [[-0.05, -0.035, -0.07], [0.10, -0.035, -0.07], [0.10, 0.035, -0.07]], radius: 0.03}
    - {type: triangle, points: [[-0.05, -0.035, -0.07], [0.10, 0.035, -0.07], [-0.05, 0.035, -0.07]], radius: 0.03}
  l_toe_link:
    - {type: line, points: [[0.03, -0.035, 0.015], [0.03, 0.035, 0.015]], radius: 0.03}
  r_thigh:
    - {type: line, points: [[0, 0, -0.05], [0, 0, -0.39]], radius: 0.065}
  r_shank:
    - {type: line, points: [[0, 0, -0.03], [0, 0, -0.38]], radius: 0.055}
  r_foot:
    - {type: triangle, points: [[-0.05, -0.035, -0.07], [0.10, -0.035, -0.07], [0.10, 0.035, -0.07]], radius: 0.03}
    - {type: triangle, points: [[-0.05, -0.035, -0.07], [0.10, 0.035, -0.07], [-0.05, 0.035, -0.07]], radius: 0.03}
  r_toe_link:
    - {type: line, points: [[0.03, -0.035, 0.015], [0.03, 0.035, 0.015]], radius: 0.03}
# Pairs worth checking (paper Fig. 16: arm–hip and arm–torso; plus leg–leg and foot–foot).
# Adjacent links (e.g. upper arm–torso through the shoulder, thigh–pelvis through the hip) are
# skipped by the loader.
self_pairs:
  - {name: arm-hip, a: [l_upper_arm, l_forearm], b: [pelvis, l_thigh]}
  - {name: arm-hip, a: [r_upper_arm, r_forearm], b: [pelvis, r_thigh]}
  - {name: arm-torso, a: [l_forearm, r_forearm], b: [torso]}
  - {name: leg-leg, a: [l_thigh, l_shank], b: [r_thigh, r_shank]}
  - {name: foot-foot, a: [l_foot, l_toe_link], b: [r_foot, r_toe_link]}
  - {name: shank-foot, a: [l_shank], b: [r_foot, r_toe_link]}
  - {name: shank-foot, a: [r_shank], b: [l_foot, l_toe_link]}
