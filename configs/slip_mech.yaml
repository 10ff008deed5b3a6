# A SLIP runner (problems/slip_mech.py): one running stride from apex to apex, 1.2 m long,
# with the least thrust and leg-swing effort. The leg spring and damper are generalized forces
# of the mechanical model; hybridopt derives the stance dynamics, the ground's push
# (foot.normal, foot.tangent) inside the friction cone, the touchdown impact and the lift-off.
name: slip_mech
model: slip_mech
transcription: {scheme: hermite-simpson, knots: 15}
sequence:
  - {mode: flight, duration: [0.05, 0.4]}
  - {mode: stance, duration: [0.1, 0.4]}
  - {mode: flight, duration: [0.05, 0.4]}
initial: {xb: 0, zb: [0.95, 1.15], vzb: 0, zf: [0.05, 0.2]}
final: {xb: 1.2, vzb: 0}
periodic: {zb: 0, vxb: 0, xf: 1.2, zf: 0, vxf: 0, vzf: 0}
bounds:
  states: {vxb: [1, 8]}
cost: {running: "(Fa/100)^2 + (tau/100)^2"}
output: {animate: true}
