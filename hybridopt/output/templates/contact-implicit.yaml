# A brick on the ground pushed 0.5 m in one second, from rest to rest, with the least effort.
# There is no mode sequence: the contact force and friction are decision variables, and
# complementarity constraints (φ ≥ 0 ⊥ λ ≥ 0) decide when the brick touches, slides or sticks.
# The built-in contact model `brick` (see `hybridopt models brick`): coordinates x, y (height),
# velocities vx, vy, a horizontal force fx, Coulomb friction mu on the ground y = 0.
#
#   hybridopt solve FILE
#   hybridopt schedule results/<name>/summary.json    the contact schedule as a hybrid `sequence:`

method: contact-implicit
model: brick
params: {mu: 0.5}

horizon: {knots: 20, duration: 1.0}       # 20 backward-Euler steps of h = T/20; [lo, hi] frees T

initial: {x: 0, y: 0, vx: 0, vy: 0}
final: {x: 0.5, y: 0, vx: 0, vy: 0}

cost:
  running: "fx^2"

complementarity: {strategy: relaxation}   # or penalty (default; faster, but local)
