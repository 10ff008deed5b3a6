# The passive compass gait of Goswami, Thuilot & Espiau (IJRR 1998) down a 3° slope, as a
# mechanical model (problems/compass_gait_mech.py): masses, positions and two point feet; the
# single-support dynamics, the stance foot's ground reaction and the heel-strike map with its
# leg swap are derived, not written. No input and no cost: one step closed through the heel
# strike is the period-one limit cycle (configs/compass_gait_passive.yaml writes the same
# walker by hand in angle coordinates).
name: compass_gait_mech_passive
model: compass_gait_mech
params: {gamma: "3*pi/180"}
transcription: {scheme: hermite-simpson, knots: 30}
sequence:
  - {mode: single, duration: [0.4, 1.2]}
bounds: {inputs: {u: [0, 0]}}
initial: {xh: 0}
final: {th1: [-0.8, -0.05]}       # the step ends with the stance foot behind the hip
periodic: {states: all, offset: {xh: free}, jump: true}
# the guess of configs/compass_gait_passive.yaml in these coordinates (angles from the slope
# normal: th1 = 3° + 0.2, th2 = −0.3 + 3°; the hip moving with the stance foot still)
guess: {simulate: {initial: {xh: 0, zh: 0.9683258812548012, th1: 0.2523598775598299,
                             th2: -0.2476401224401701, vxh: 0.9683258812548012,
                             vzh: 0.24968978291494548, w1: -1.0, w2: -0.4}}}
output: {animate: true}
