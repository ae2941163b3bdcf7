# Hold-out catalogue (issue 22): mostly soft heavy boxes on the paper's pallet. Written before any planner
# was trained across catalogues; it is for evaluation only: never train on it, never tune on it (a planner
# that saw it is no longer measured on boxes it never saw). Sizes in inches, densities in kg/m^3, rigidity
# dimensionless (0.5 = soft, 3 = hard); everything but the boxes as in paper.yaml.
name: holdout_soft_heavy
unit: inch
pallet: {length: 25, width: 25, max_height: 20, resolution: 1}
buffer_size: 5
orientations: all
# 38 boxes, 34 of them dense (1,800-3,000 kg/m^3) yet soft (rigidity 0.7-1): a 6 x 6 x 6 of them weighs
# ~87 N and its top bears ~114 N, so one stands on another and two crush it. Volume 8,420 in^3 of 12,500 (0.67).
boxes:
  - {size: [6, 6, 6], density: 2500, rigidity: 0.7, count: 10}   # soft, heavy
  - {size: [8, 6, 5], density: 2000, rigidity: 0.8, count: 10}   # soft, heavy
  - {size: [10, 8, 4], density: 1800, rigidity: 0.7, count: 6}   # soft, heavy, wide
  - {size: [6, 5, 4], density: 3000, rigidity: 1.0, count: 8}    # soft-ish, heavy, small
  - {size: [7, 7, 5], density: 4000, rigidity: 3, count: 4}      # hard, heavy
noise: {xy_std: 0.05, yaw_std_deg: 5}
stability: {drift: 0.75, tilt_deg: 8, sink: 0.5}
physics:
  friction: 0.5
  crush: {coefficient_pa: 10000, exponent: 2, travel: 2.0, max_travel_fraction: 0.4}
episode: {empty_slot_penalty: -1.0}
