# Hold-out catalogue (issue 22): mostly flat boxes on the paper's pallet. Written before any planner was
# trained across catalogues; it is for evaluation only: never train on it, never tune on it (a planner that
# saw it is no longer measured on boxes it never saw). Sizes in inches, densities in kg/m^3, rigidity
# dimensionless (0.5 = soft, 3 = hard); everything but the boxes as in paper.yaml.
name: holdout_flat
unit: inch
pallet: {length: 25, width: 25, max_height: 20, resolution: 1}
buffer_size: 5
orientations: all
# 48 boxes, 34 of them 2-3 in thin; volume 7,872 in^3 of 12,500 (0.63).
boxes:
  - {size: [8, 8, 2], density: 500, rigidity: 0.5, count: 12}    # soft, flat
  - {size: [10, 6, 2], density: 600, rigidity: 0.8, count: 12}   # soft, flat
  - {size: [12, 8, 3], density: 400, rigidity: 1.5, count: 8}    # firm, flat, wide
  - {size: [6, 6, 3], density: 4000, rigidity: 3, count: 10}     # hard, heavy, flat
  - {size: [9, 7, 4], density: 3000, rigidity: 2.5, count: 6}    # hard, heavy
noise: {xy_std: 0.05, yaw_std_deg: 5}
stability: {drift: 0.75, tilt_deg: 8, sink: 0.5}
physics:
  friction: 0.5
  crush: {coefficient_pa: 10000, exponent: 2, travel: 2.0, max_travel_fraction: 0.4}
episode: {empty_slot_penalty: -1.0}
