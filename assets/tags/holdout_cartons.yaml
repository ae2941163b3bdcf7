# AprilTag (36h11) id -> the box it is stuck on, for the hold-out catalogue assets/scenarios/holdout_cartons.yaml
# (the real cell's pallet and arm with new cartons), so its pallets can be built on the real-cell dry run. One tag
# per physical box: two types come twice. The tag sits at the centre of the box's top face, its x axis along
# the box's length (first size entry).
family: tag36h11
tag_size_m: 0.10
unit: inch
tags:
  0: {size: [12, 8, 6], density: 900, rigidity: 2.5}
  1: {size: [12, 8, 6], density: 900, rigidity: 2.5}
  2: {size: [16, 12, 6], density: 500, rigidity: 3}
  3: {size: [10, 10, 8], density: 1400, rigidity: 3}
  4: {size: [14, 10, 6], density: 300, rigidity: 1.2}
  5: {size: [12, 12, 5], density: 180, rigidity: 0.5}
  6: {size: [12, 12, 5], density: 180, rigidity: 0.5}
  7: {size: [16, 8, 6], density: 200, rigidity: 0.6}
  8: {size: [12, 10, 10], density: 120, rigidity: 0.8}
  9: {size: [8, 8, 8], density: 250, rigidity: 0.7}
