# AprilTag (36h11) id -> the box it is stuck on, for the `real` preset (assets/scenarios/real.yaml).
# Sizes in inches as in the preset; density kg/m^3; rigidity as in the preset. One tag per physical
# box: the 12x12x8 hard carton comes twice, so two ids name it. The tag sits at the centre of the
# box's top face, its x axis along the box's length (first size entry).
family: tag36h11
tag_size_m: 0.10
unit: inch
tags:
  0: {size: [12, 12, 8], density: 400, rigidity: 3}
  1: {size: [12, 12, 8], density: 400, rigidity: 3}
  2: {size: [12, 12, 6], density: 1200, rigidity: 3}
  3: {size: [12, 12, 8], density: 600, rigidity: 2}
  4: {size: [12, 6, 8], density: 1500, rigidity: 3}
  5: {size: [12, 10, 8], density: 150, rigidity: 0.5}
  6: {size: [12, 12, 6], density: 150, rigidity: 0.5}
  7: {size: [12, 8, 8], density: 200, rigidity: 0.7}
  8: {size: [12, 12, 4], density: 150, rigidity: 0.6}
