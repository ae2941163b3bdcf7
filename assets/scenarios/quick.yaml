# A small problem for tests and demos: 12 x 12 in pallet, 10 in high, 8 boxes of the paper's
# soft and hard kinds, buffer 2. Runs in seconds.
name: quick
unit: inch
pallet: {length: 12, width: 12, max_height: 10, resolution: 1}
buffer_size: 2
orientations: all
boxes:
  - {size: [6, 6, 2], density: 500, rigidity: 0.5, count: 3}
  - {size: [6, 6, 4], density: 500, rigidity: 0.5, count: 2}
  - {size: [6, 6, 4], density: 5000, rigidity: 3, count: 2}
  - {size: [6, 4, 4], density: 5000, rigidity: 3, count: 1}
noise: {xy_std: 0.05, yaw_std_deg: 5}
# Executed placements are exact unless `execution_noise` is set or `--execution-noise` is given.
stability: {drift: 0.75, tilt_deg: 8, sink: 0.5}
physics:
  friction: 0.5
  crush: {coefficient_pa: 10000, exponent: 2, travel: 2.0, max_travel_fraction: 0.4}
episode: {empty_slot_penalty: -1.0}
