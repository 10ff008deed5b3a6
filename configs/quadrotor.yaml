# The course's 3D quadrotor turns half round (180° yaw) while it flies 2 m forward, 1 m
# sideways and climbs 0.5 m in 3 s, starting and ending at hover, with minimum rotor effort.
# The quaternion is kept on the unit sphere by a path constraint at every knot. At the two
# ends the vector part is fixed and the remaining component is left in a range, so the norm
# constraint pins it (fixing all four as well would make that constraint redundant at the
# fixed knots, and Ipopt then stalls on the degenerate Jacobian).
#
# `hybridopt track configs/quadrotor.yaml` then tracks the solved trajectory with TVLQR on
# reduced (12-state) Jacobians from a start 10 cm and 10° off, and replays the same inputs
# open loop from that start for comparison.
name: quadrotor
model: quadrotor
sequence:
  - {mode: flight, knots: 40, duration: 3.0}
transcription: {scheme: hermite-simpson}
initial: {x: 0, y: 0, z: 1, qw: [0.5, 1.5], qx: 0, qy: 0, qz: 0,
          vx: 0, vy: 0, vz: 0, wx: 0, wy: 0, wz: 0}
final: {x: 2, y: 1, z: 1.5, qw: 0, qx: 0, qy: 0, qz: [0.5, 1.5],
        vx: 0, vy: 0, vz: 0, wx: 0, wy: 0, wz: 0}
constraints:
  - "qw^2 + qx^2 + qy^2 + qz^2 == 1"
cost:
  running: "u1^2 + u2^2 + u3^2 + u4^2"
solver: {max_iter: 500}
tracking:
  reference: trajectory
  perturb: {x: 0.06, y: -0.08, attitude: {roll: 10}}   # 10 cm and 10° off the start
  Q: {x: 10, y: 10, z: 10, attitude: 10}               # velocities and rates: 1
  R: 1
  duration: 3.0                                         # the trajectory's own length
  dt: 0.01
  substeps: 10
