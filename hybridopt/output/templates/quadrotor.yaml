# A quadrotor flies 1 m forward and 0.5 m up in 2 s, from hover to hover, with the least rotor
# effort. The built-in model `quadrotor` (see `hybridopt models quadrotor`): position x, y, z,
# attitude quaternion qw..qz (body to world), body velocity vx..vz, body rates wx..wz, four
# rotor inputs u1..u4 in [0, 3] (hover is about 1.23 each).
#
#   hybridopt solve FILE
#   hybridopt track FILE     also track the trajectory with TVLQR in closed loop (see `tracking:`)

model: quadrotor

sequence:
  - {mode: flight, knots: 15, duration: 2.0}

initial: {x: 0, y: 0, z: 1, qw: 1, qx: 0, qy: 0, qz: 0, vx: 0, vy: 0, vz: 0, wx: 0, wy: 0, wz: 0}
final: {x: 1, y: 0, z: 1.5, qw: 1, qx: 0, qy: 0, qz: 0, vx: 0, vy: 0, vz: 0, wx: 0, wy: 0, wz: 0}

constraints:
  - "qw^2 + qx^2 + qy^2 + qz^2 == 1"     # the attitude stays a unit quaternion

cost:
  running: "u1^2 + u2^2 + u3^2 + u4^2"

tracking:                                 # used by `hybridopt track` only
  reference: trajectory
  perturb: {x: 0.05, attitude: {roll: 5}} # start 5 cm and 5° off
  duration: 2.0
