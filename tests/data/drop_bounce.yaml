# A ball dropped from 1 m: the first phase must end on the ground (guard z), the jump
# reverses vz with restitution e, the second phase ends at the apex (vz = 0). The free
# durations have closed forms: T1 = sqrt(2 h/g), T2 = e sqrt(2 h/g), apex = e² h.
name: drop_bounce
model:
  states: {z: [0, null], vz: [null, null]}
  params: {g: 9.81, e: 0.8}
  guards: {ground: z}
  modes:
    flight:
      dynamics: {z: vz, vz: "-g"}
  transitions:
    - {from: flight, to: flight, guard: ground, jump: {vz: "-e*vz"}}
sequence:
  - {mode: flight, knots: 8, duration: [0.1, 1.0]}
  - {mode: flight, knots: 8, duration: [0.1, 1.0]}
initial: {z: 1, vz: 0}
final: {vz: 0}
solver: {print_level: 0}
