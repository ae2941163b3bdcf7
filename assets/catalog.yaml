# One line per bundled asset, as `pallet assets` lists it. The names are the files' (or, for
# checkpoints, the folders') names under assets/; tests/test_bundled.py keeps this file and the
# folders in step. Each name works wherever its option takes a path (`--preset paper`,
# `--plan real_three`, `--checkpoint real`, `--calibration cell_nd402`); a path that exists wins.
scenarios:
  general: "training distribution (issue 22): the paper's pallet and buffer, a new catalog of 2-6 random box types every episode"
  general_cell: "training distribution (issue 22): the real cell (pallet, buffer 1, rotation about z, arm), a new catalog of 2-8 random box types every episode"
  holdout_cartons: "hold-out (issue 22; never trained on): the real cell's pallet and arm, 10 cartons of 8 new sizes, buffer 1"
  holdout_flat: "hold-out (issue 22; never trained on): the paper's pallet, 48 mostly flat boxes of 5 new types, buffer 5"
  holdout_soft_heavy: "hold-out (issue 22; never trained on): the paper's pallet, 38 mostly soft heavy boxes of 5 types, buffer 5"
  paper: "the paper's simulation setting: 25 x 25 in pallet, 20 in high, 40 soft and hard boxes of 4 types, buffer 5"
  quick: "a small problem for tests and demos: 12 x 12 in pallet, 10 in high, 8 boxes, buffer 2; runs in seconds"
  real: "the paper's real cell: 24 x 24 in pallet, 20 in high, 9 large cartons of 8 types, buffer 1, rotation about z only"
plans:
  example: "paper: 30 boxes in three layers, the hard ones at the bottom; the pile holds"
  hard_on_soft: "paper: a hard 6 in cube on a soft one; the soft top gives way (unstable: sink)"
  real_three: "real: three cartons, two side by side and one stacked on the first; the pile holds"
checkpoints:
  general: "the learned planner trained across random catalogs (the paper planner fine-tuned on the general scenario's draws); the default for a catalog no bundled planner was trained on; serves any boxes up to 25x25x20 cells, buffer 5, all orientations"
  general_cell: "the learned planner trained across random catalogs on the real cell (the real planner fine-tuned on general_cell's draws); the default for a new catalog on that cell; serves any boxes up to 24x24x20 cells, buffer 1, about z only"
  paper: "the learned planner for the paper scenario (per-cell policy, online learned mask, greedy warm start); serves any boxes up to 25x25x20 cells, buffer 5, all orientations"
  real: "the learned planner for the real scenario (per-cell policy, online learned mask, greedy warm start); serves any boxes up to 24x24x20 cells, buffer 1, about z only"
calibrations:
  cell: "the real cell: UR5e, suction tool, camera, drives described by the bundled CiA 402 EDS; the default"
  cell_nd402: "the same cell on six third-party standard CiA 402 drives (ND-402, mandatory objects only)"
  cell_fast: "the same cell with joints 4x faster (acceleration 16x), for quick dry runs: same geometry, same reach"
