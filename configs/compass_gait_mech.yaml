# The compass gait actuated on level ground (problems/compass_gait_mech.py, gamma = 0): one
# step closed through the heel strike and leg swap, at 0.3 m/s on average (a terminal penalty on
# the free stride against speed × step time), with the least hip-torque effort.
# Everything mechanical — dynamics, ground reaction in the friction cone, impact map — is derived
# from the model's masses, positions and feet.
name: compass_gait_mech
model: compass_gait_mech
transcription: {scheme: hermite-simpson, knots: 30}
sequence:
  - {mode: single, duration: [0.4, 1.2]}
initial: {xh: 0}
final: {th1: [-0.8, -0.05]}
periodic: {states: all, offset: {xh: free}, jump: true}
cost:
  running: "u^2"
  terminal: "1e4*(offset.xh - 0.3*T)^2"
guess: {simulate: {initial: {xh: 0, zh: 0.9800665778412416, th1: 0.2, th2: -0.3,
                             vxh: 0.9800665778412416, vzh: 0.19866933079506122, w1: -1.0,
                             w2: -0.4}}}
output: {animate: true}
