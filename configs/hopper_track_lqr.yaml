# The three-hop hopper of configs/hopper.yaml (stance, then three flight/stance pairs, 1.5 m
# forward from rest to rest, least effort), tracked in closed loop from a perturbed start.
#
# `hybridopt track configs/hopper_track_lqr.yaml` solves it, then runs the plant in the
# event-based simulator from a start 2 cm high and 0.1 m/s fast: the plant lands when ITS foot
# reaches the ground (lift-off at the planned times), and hybrid TVLQR maps the cost-to-go
# through every landing with the saltation matrix. The same run with the naive jump Jacobian
# (`saltation: false`) and the plan's inputs replayed open loop are reported beside it.
name: hopper_track_lqr
model: hopper
transcription: {scheme: trapezoidal, knots: 20}
sequence:
  - {mode: stance, duration: [0.2, 0.5]}
  - repeat: 3
    phases:
      - {mode: flight, duration: [0.25, 0.5]}
      - {mode: stance, duration: [0.2, 0.5]}
initial: {xb: 0, zb: 1, xf: 0, zf: 0, vxb: 0, vzb: 0, vxf: 0, vzf: 0}
final: {xb: 1.5, zb: 1, xf: 1.5, zf: 0, vxb: 0, vzb: 0, vxf: 0, vzf: 0}
cost:
  running: "F^2 + tau^2"
tracking:
  reference: trajectory
  perturb: {zb: 0.02, vxb: 0.1}          # body 2 cm high and 0.1 m/s fast
  Q: {xb: 30, zb: 30, xf: 30, zf: 30}    # velocities: 1
  R: 0.1
  duration: 2.6                          # the 1.56 s plan, then 1 s holding its end
  dt: 0.01
  saltation: true
