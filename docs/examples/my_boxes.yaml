# A user's own catalog (issue 22, item 4): the example of a dedicated fine-tune from the general planner,
# `pallet train --scenario docs/examples/my_boxes.yaml --warm-start general`. Not a hold-out: a retrain
# trains on it. The paper's pallet, a buffer of 3 and 31 boxes of 5 types a parcel shop might stack:
# light soft mailers, mid cartons, heavy hard cases. Volume 8,428 in^3 of 12,500 (0.67).
name: my_boxes
unit: inch
pallet: {length: 25, width: 25, max_height: 20, resolution: 1}
buffer_size: 3
orientations: all
boxes:
  - {size: [10, 7, 3], density: 250, rigidity: 0.6, count: 10}   # soft mailer
  - {size: [8, 8, 5], density: 700, rigidity: 1.5, count: 8}     # firm carton
  - {size: [12, 8, 6], density: 350, rigidity: 1.0, count: 3}    # light wide carton
  - {size: [6, 6, 5], density: 3500, rigidity: 3, count: 6}      # hard heavy case
  - {size: [10, 6, 4], density: 1800, rigidity: 2.2, count: 4}   # hard case
noise: {xy_std: 0.05, yaw_std_deg: 5}
stability: {drift: 0.75, tilt_deg: 8, sink: 0.5}
physics:
  friction: 0.5
  crush: {coefficient_pa: 10000, exponent: 2, travel: 2.0, max_travel_fraction: 0.4}
episode: {empty_slot_penalty: -1.0}
