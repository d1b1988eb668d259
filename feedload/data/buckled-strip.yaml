# feedload bench mount: a BUCKLED STRIP whose reachable branch folds inside the swept arc.
# Illustrative numbers, like configs/naval30.yaml's; not a real mount. The example's lower
# guide never meets a fold on the branches it can reach, so its slews never snap; this one
# does, and shows what `feedload path` does at a fold.
#
# The lower guide is a straight 13-piece strip (0.96 m long) whose end is pushed 10 % towards
# its start and 0.03 m sideways: it buckles into one of two bows. The "train" axis turns the
# end fitting about the y axis through its own centre, so the bows exist over different
# ranges: bow A from -40 deg up to a fold near +31.5 deg, bow B from a fold near -27.6 deg
# up to +40 deg. Assembled at train +36 deg (only bow B exists there), a slew down past
# -27.6 deg snaps onto bow A, and back up past +31.5 deg snaps onto bow B again.
# The upper guide is the example's, over 20..40 deg elevation (no fold there).
# The strip bends about one axis only (bend_x 10 x bend_y): `feedload validate` warns that
# this is past the search's tested stiffness ratios. It is the asymmetric strip of
# tests/workflows/test_envelope.py, whose bows, folds and envelope are checked there by hand.
chain:
  linear_density: 18.0      # rho [kg/m]
  speed: 3.5                # v [m/s]
  friction: 0.18            # f [-]
  fixed_guide_force: 0.0    # F_f [N]
mount:
  train_axis:     {point: [0.03, 0.0, 0.864], direction: [0.0, 1.0, 0.0]}   # through the end fitting
  elevation_axis: {point: [0, 0, 2.6], direction: [0, -1, 0]}
guides:
  lower:
    moves_with: train
    pieces: 13
    piece_length: 0.08
    stiffness: {bend_x: 300.0, bend_y: 30.0, twist: 300.0, axial: 5.0e5}
    start: {position: [0.0, 0.0, 0.0],    direction: [0.0, 0.0, 1.0], normal: [1.0, 0.0, 0.0]}
    end:   {position: [0.03, 0.0, 0.864], direction: [0.0, 0.0, 1.0], normal: [1.0, 0.0, 0.0]}
  upper:
    moves_with: elevation
    pieces: 12
    piece_length: 0.08
    stiffness: {bend_x: 80.0, bend_y: 30.0, twist: 25.0, axial: 5.0e5}
    start: {position: [0.10, 0, 1.80],     direction: [0, 0, 1],      normal: [1, 0, 0]}
    end:   {position: [-0.15, 0.25, 2.45], direction: [0, -0.6, 0.8], normal: [1, 0, 0]}
grid:                        # inclusive ranges [deg]; the train range is also the arc the
  train:     {start: -40, stop: 40, step: 2}     # path's branch labels are searched over
  elevation: {start: 20,  stop: 40, step: 10}
load_model: paper
gravity: [0, 0, -9.80665]
assembly: {train: 36.0, elevation: 30.0}
