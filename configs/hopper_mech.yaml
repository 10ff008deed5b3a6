# The one-legged hopper: three hops forward by 1.5 m, from rest to rest, with the least effort.
# Stance, then three flight/stance pairs; every phase's duration is free. The model
# (problems/hopper.py) keeps the leg length in [lmin, lmax] and, in stance, the ground's push
# inside the friction cone.
name: hopper_mech
model: hopper_mech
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
output: {animate: true}
