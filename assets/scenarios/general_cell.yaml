# Training distribution of a general planner for the real cell: the real cell of
# real.yaml (its 24 x 24 in pallet and 20 in stack limit, buffer 1, rotation about z only, its placement
# error and its arm's reach) with a new box catalog drawn at every episode (catalog_draw). The ranges are the
# cell's, not any catalog's: sides from 4 in (the suction tool's smallest top) to 16 in (two thirds of the
# pallet; the infeed table takes boxes up to about 17 in across), heights 2-10 in, densities up to the
# reference catalog's 1,500 kg/m^3 (log-uniform; the scales boxes are read on), rigidities 0.5-3, and boxes
# until they fill 50-72 % of the pallet (real.yaml: 70 %). The real catalog lies inside it; the hold-out
# catalogs (holdout_*.yaml) are never trained on. `boxes` is the reference catalog: real.yaml's.
name: general_cell
unit: inch
pallet: {length: 24, width: 24, max_height: 20, resolution: 1}
buffer_size: 1
orientations: z_only
boxes:
  - {size: [12, 12, 8], density: 400, rigidity: 3, count: 2}
  - {size: [12, 12, 6], density: 1200, rigidity: 3, count: 1}
  - {size: [12, 12, 8], density: 600, rigidity: 2, count: 1}
  - {size: [12, 6, 8], density: 1500, rigidity: 3, count: 1}
  - {size: [12, 10, 8], density: 150, rigidity: 0.5, count: 1}
  - {size: [12, 12, 6], density: 150, rigidity: 0.5, count: 1}
  - {size: [12, 8, 8], density: 200, rigidity: 0.7, count: 1}
  - {size: [12, 12, 4], density: 150, rigidity: 0.6, count: 1}
catalog_draw:
  types: [2, 8]
  side: [4, 16]
  height: [2, 10]
  density: [100, 1500]
  rigidity: [0.5, 3]
  fill: [0.5, 0.72]
  max_boxes: 20
noise: {xy_std: 0.05, yaw_std_deg: 5}
execution_noise: {xy_std: 0.08, yaw_std_deg: 1.0}
stability: {drift: 0.75, tilt_deg: 8, sink: 0.5}
physics:
  friction: 0.5
  crush: {coefficient_pa: 10000, exponent: 2, travel: 2.0, max_travel_fraction: 0.4}
episode: {empty_slot_penalty: -1.0}
arm: cell
