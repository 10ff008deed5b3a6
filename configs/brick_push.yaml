# The brick at rest on the ground is pushed by a horizontal force fx (|fx| <= 20 N) to a goal
# 1 m away and must be at rest there at t = 2 s, with minimum effort. Friction (mu = 0.5)
# sticks until the push exceeds mu m g and brakes the slide.
name: brick_push
model: brick
method: contact-implicit
horizon: {knots: 40, duration: 2.0}
initial: {x: 0, y: 0, vx: 0, vy: 0}
final: {x: 1, y: 0, vx: 0, vy: 0}
cost:
  running: "fx^2"
