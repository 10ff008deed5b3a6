# A bouncing ball thrown so that it lands on an aim point 4 m away at its third impact, with
# the least kinetic energy at the end. Between impacts it flies freely; at an impact the guard
# z = 0 is met and the jump map reverses and shrinks the vertical velocity (restitution e).
#
#   hybridopt solve FILE --animate     also writes animation.gif
#   hybridopt report results/<name>    an HTML page with the x–z view and a time slider

model:
  states: {x: null, z: [0, null], vx: [-20, 20], vz: [-20, 20]}   # name -> [lo, hi]; null = unbounded
  params: {g: 9.81, e: 0.8}              # defaults; a problem may override them under `params:`
  guards: {ground: z}                    # φ(x) = z: kept ≥ 0 at every knot, = 0 at an impact
  modes:
    flight: {dynamics: {x: vx, z: vz, vx: "0", vz: "-g"}}
  transitions:                           # at a switch: φ = 0, then x⁺ = jump(x⁻)
    - {from: flight, to: flight, guard: ground, jump: {vz: "-e*vz"}}   # other states carry over
  drawing:                               # how the x–z view and the animation draw it
    bodies: [{name: ball, x: x, z: z, radius: 0.08}]

sequence:                                # three flights, each ending at an impact
  - repeat: 3
    phases: [{mode: flight, knots: 10, duration: [0.05, 2.0]}]   # free durations in [lo, hi]

initial: {x: 0, z: 1}                    # thrown from 1 m up; the velocity is the optimizer's choice
final: {x: 4, z: 0}                      # the third impact lands at x = 4

cost:
  terminal: "0.5*(vx^2 + vz^2)"          # of the final state (and T, the total duration)
