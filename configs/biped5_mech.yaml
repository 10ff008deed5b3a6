# A five-link planar biped with RABBIT's numbers (problems/biped5_mech.py) walking one periodic
# 0.4 m step: single support on foot1, then foot2's heel strike with foot1 released and the legs
# relabelled, closed through that impact. Torques at hips and knees, least squared torque. The
# 7-coordinate floating-base dynamics with the stance foot held (a 9 × 9 KKT system), the
# ground's push, the swing foot kept above the ground and the impact map are all derived.
name: biped5_mech
model: biped5_mech
transcription: {scheme: hermite-simpson, knots: 20}
sequence:
  - {mode: single, duration: [0.3, 0.8]}
initial: {x: 0, z: [0.6, 0.85], aT: [-0.3, 0.3], af1: [0.0, 0.5], at1: [0.0, 0.5],
          af2: [-0.5, 0.0], at2: [-0.7, 0.0]}
final: {af1: [-0.5, 0.0], at1: [-0.7, 0.0], af2: [0.0, 0.5], at2: [0.0, 0.5]}
periodic: {states: all, offset: {x: 0.4}, jump: true}
constraints:
  - "af1 - at1 >= 0"              # knees bend one way only
  - "af2 - at2 >= 0"
cost: {running: "(uh1^2 + uk1^2 + uh2^2 + uk2^2)/100"}
output: {animate: true}
