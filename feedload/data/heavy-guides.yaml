# feedload example mount with heavy guides: the example mount (naval30.yaml) whose two
# guides weigh 0.3 kg a piece and carry the belt (18 kg/m x 0.08 m = 1.44 kg a piece), as
# issue 29 describes. ILLUSTRATIVE numbers, like naval30.yaml's. The lower guide's 23
# interior pieces then weigh 23 x 1.74 kg x 9.80665 m/s^2 = 392 N, 15 times its Euler load
# 4 pi^2 EI / L^2 = 25.7 N (EI = 30 N m/rad x 0.08 m, L = 1.92 m): its weight, not its end
# fittings, sets its shape. `feedload validate` prints these ratios.
chain:
  linear_density: 18.0      # rho [kg/m]
  speed: 3.5                # v [m/s]
  friction: 0.18            # f [-]
  fixed_guide_force: 0.0    # F_f [N], optional, default 0
mount:
  train_axis:     {point: [0, 0, 0],   direction: [0, 0, 1]}    # ship frame
  elevation_axis: {point: [0, 0, 2.6], direction: [0, -1, 0]}   # turret frame
guides:
  lower:
    moves_with: train               # train | elevation
    mass_per_piece: 0.3             # [kg], each piece at its centre; optional, default 0
    carries_belt_weight: true       # the belt lies in the guide; optional, default false
    pieces: 25                      # n, counting B_0 and B_{n-1}
    piece_length: 0.08              # l [m], centre to centre
    stiffness: {bend_x: 80.0, bend_y: 30.0, twist: 25.0, axial: 5.0e5}  # k_x k_y k_z [N m/rad], k_d [N/m]
    start: {position: [0.20, 0, 0],    direction: [0, 0, 1], normal: [1, 0, 0]}
    end:   {position: [0.10, 0, 1.80], direction: [0, 0, 1], normal: [1, 0, 0]}  # pose at angle 0
  upper:
    moves_with: elevation
    mass_per_piece: 0.3
    carries_belt_weight: true
    pieces: 12
    piece_length: 0.08
    stiffness: {bend_x: 80.0, bend_y: 30.0, twist: 25.0, axial: 5.0e5}
    start: {position: [0.10, 0, 1.80],     direction: [0, 0, 1],      normal: [1, 0, 0]}
    end:   {position: [-0.15, 0.25, 2.45], direction: [0, -0.6, 0.8], normal: [1, 0, 0]}
grid:                                 # inclusive ranges [deg]
  train:     {start: -180, stop: 180, step: 1}
  elevation: {start: -10,  stop: 85,  step: 1}
load_model: paper                     # paper | capstan
gravity: [0, 0, -9.80665]             # optional [m/s^2]
