# The course's falling brick, dropped from 0.5 m with 2 m/s of sideways speed: it lands
# (no bounce), slides on the ground with Coulomb friction (mu = 0.5) and stops. No input and
# no cost: the NLP is a time-stepping simulation whose contact schedule is found by the
# complementarity constraints.
name: brick_drop
model: brick
method: contact-implicit
horizon: {knots: 50, duration: 1.0}
initial: {x: 0, y: 0.5, vx: 2, vy: 0}
bounds:
  inputs: {fx: [0, 0]}
complementarity: {strategy: penalty}
