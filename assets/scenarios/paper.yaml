# The paper's simulation setting (Zhang et al., Table I and Sec. IV-A). Sizes in inches,
# densities in kg/m^3, rigidity dimensionless (0.5 = soft, 3 = hard).
name: paper
unit: inch
pallet: {length: 25, width: 25, max_height: 20, resolution: 1}
buffer_size: 5
orientations: all
boxes:
  - {size: [6, 6, 4], density: 500, rigidity: 0.5, count: 10}
  - {size: [6, 6, 6], density: 500, rigidity: 0.5, count: 10}
  - {size: [6, 6, 6], density: 5000, rigidity: 3, count: 10}
  - {size: [8, 6, 6], density: 5000, rigidity: 3, count: 10}
# Placement noise used when labelling: x-y ~ N(0, 0.05 in), yaw ~ N(0, 5 deg).
noise: {xy_std: 0.05, yaw_std_deg: 5}
# Executed placements are exact, as in the paper's experiments and its released code; turn noise on
# with `execution_noise: {...}` here or `--execution-noise` on the command line (which then uses the
# labelling noise above).
# Verdict thresholds per box, against its reference (placed or last settled) pose.
# drift: x-y displacement (in); tilt_deg: tilt of its vertical axis; sink: drop of its top
# relative to the tops it rests on (in).
stability: {drift: 0.75, tilt_deg: 8, sink: 0.5}
physics:
  friction: 0.5
  # A box top bears coefficient_pa * rigidity^exponent Pa of its area before it buckles by
  # `travel` in (a box compression test in miniature). A 6x6-in soft top bears ~58 N: below half
  # the weight of a hard 6x6x6 (87 N), above two light 6x6x6 boxes (35 N). A hard top bears ~2 kN.
  crush: {coefficient_pa: 10000, exponent: 2, travel: 2.0, max_travel_fraction: 0.4}
episode: {empty_slot_penalty: -1.0}
