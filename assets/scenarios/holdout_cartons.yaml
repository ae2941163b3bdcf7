# Hold-out catalogue (issue 22): new carton sizes on the real cell's pallet. Written before any planner was
# trained across catalogues; it is for evaluation only: never train on it, never tune on it (a planner that
# saw it is no longer measured on boxes it never saw). Sizes in inches, densities in kg/m^3, rigidity
# dimensionless (0.5 = soft, 3 = hard); everything but the boxes as in real.yaml (buffer 1, rotation
# about z only, the real cell's placement error and its arm's reach).
name: holdout_cartons
unit: inch
pallet: {length: 24, width: 24, max_height: 20, resolution: 1}
buffer_size: 1
orientations: z_only
# 10 cartons of 8 types, none of real.yaml's sizes; four hard, six soft. Volume 7,864 in^3 of 11,520 (0.68).
boxes:
  - {size: [12, 8, 6], density: 900, rigidity: 2.5, count: 2}    # hard
  - {size: [16, 12, 6], density: 500, rigidity: 3, count: 1}     # hard, wide
  - {size: [10, 10, 8], density: 1400, rigidity: 3, count: 1}    # hard, heavy
  - {size: [14, 10, 6], density: 300, rigidity: 1.2, count: 1}   # firm
  - {size: [12, 12, 5], density: 180, rigidity: 0.5, count: 2}   # soft, light
  - {size: [16, 8, 6], density: 200, rigidity: 0.6, count: 1}    # soft, long
  - {size: [12, 10, 10], density: 120, rigidity: 0.8, count: 1}  # soft, light, tall
  - {size: [8, 8, 8], density: 250, rigidity: 0.7, count: 1}     # soft, small
noise: {xy_std: 0.05, yaw_std_deg: 5}
execution_noise: {xy_std: 0.08, yaw_std_deg: 1.0}
stability: {drift: 0.75, tilt_deg: 8, sink: 0.5}
physics:
  friction: 0.5
  crush: {coefficient_pa: 10000, exponent: 2, travel: 2.0, max_travel_fraction: 0.4}
episode: {empty_slot_penalty: -1.0}
arm: cell
