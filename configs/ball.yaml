# A bouncing ball thrown from 1 m high must land on an aim point 4 m away at its third impact,
# arriving as slowly as possible. The unknowns are the launch velocity and the flight times;
# each impact reverses and scales the vertical velocity (restitution e).
name: ball
model:
  states:
    x: [null, null]
    z: [0, null]
    vx: [-20, 20]
    vz: [-20, 20]
  params: {g: 9.81, e: 0.8}
  guards:
    ground: z
  modes:
    flight:
      dynamics: {x: vx, z: vz, vx: "0", vz: "-g"}
  transitions:
    - {from: flight, to: flight, guard: ground, jump: {vz: "-e*vz"}}
  drawing:
    bodies: [{name: ball, x: x, z: z, radius: 0.08, color: C3}]
    ground: 0
sequence:
  - repeat: 3
    phases:
      - {mode: flight, knots: 10, duration: [0.05, 2.0]}
transcription: {scheme: hermite-simpson}
initial: {x: 0, z: 1}
final: {x: 4, z: 0}
cost:
  terminal: "0.5*(vx^2 + vz^2)"
