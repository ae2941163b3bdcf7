# Catalogs drawn at random (issue 22): what the general planner trains on. The paper's pallet, buffer and
# physics; every episode draws a new box catalog (pallet_suite/catalog_draw.py): 2-6 types with sides of
# 4-13 in, heights of 2-10 in, densities of 100-5,000 kg/m^3 (log-uniform) and rigidities of 0.5-3, boxes of
# those types until they fill up to 50-70 % of the pallet (at most 60). The paper's and the real cell's catalogs lie
# inside this distribution and are not the whole of it; the hold-out catalogs (holdout_*.yaml) were written
# before it and are never trained on. `boxes` is the reference catalog (the paper's): it sets the scales a
# planner reads densities and rigidities against.
name: general
unit: inch
pallet: {length: 25, width: 25, max_height: 20, resolution: 1}
buffer_size: 5
orientations: all
boxes:
  - {size: [6, 6, 4], density: 500, rigidity: 0.5, count: 10}
  - {size: [6, 6, 6], density: 500, rigidity: 0.5, count: 10}
  - {size: [6, 6, 6], density: 5000, rigidity: 3, count: 10}
  - {size: [8, 6, 6], density: 5000, rigidity: 3, count: 10}
catalog_draw:
  types: [2, 6]
  side: [4, 13]
  height: [2, 10]
  density: [100, 5000]
  rigidity: [0.5, 3]
  fill: [0.5, 0.7]
  max_boxes: 60
noise: {xy_std: 0.05, yaw_std_deg: 5}
stability: {drift: 0.75, tilt_deg: 8, sink: 0.5}
physics:
  friction: 0.5
  crush: {coefficient_pa: 10000, exponent: 2, travel: 2.0, max_travel_fraction: 0.4}
episode: {empty_slot_penalty: -1.0}
