# The course's fixed-schedule hopper: the modes switch every 0.5 s over 4.4 s (stance first and
# last, nine phases, the last one 0.4 s), and the body tracks a reference path given as an expression of t:
#   xb_ref(t) = -1 + 2 t / 4.4   (steady progress from x = -1 to x = 1)
#   zb_ref(t) = 1 - 0.3 sin(2 pi t)   (one bob per stance/flight cycle: lowest mid-stance,
#                                      highest mid-flight; a 0.5 s ballistic flight rises
#                                      g (0.25 s)^2 / 2 = 0.31 m)
# (and their time derivatives for vxb, vzb), with the foot following the same forward progress
# and the leg force near the body's weight.
# (The course's reference 1 + 0.5 sin(2 pi t) puts the peaks in stance and the troughs in
# flight, against the physics; the optimum then bobs in antiphase to it.) The knots are fine
# enough that an open-loop replay of the inputs (`hybridopt verify`) stays within tolerance.
name: hopper_track
model: hopper
transcription: {scheme: hermite-simpson, knots: 30}
sequence:  # 8 phases of 0.5 s, then the last stance of 0.4 s: 4.4 s in all
  - {mode: stance, duration: 0.5}
  - repeat: 3
    phases:
      - {mode: flight, duration: 0.5}
      - {mode: stance, duration: 0.5}
  - {mode: flight, duration: 0.5}
  - {mode: stance, duration: 0.4, knots: 24}
initial: {xb: -1, zb: 1, xf: -1, zf: 0, vxb: 0, vzb: 0, vxf: 0, vzf: 0}
final: {xb: 1, xf: 1, zf: 0, vxb: 0, vzb: 0, vxf: 0, vzf: 0}
cost:
  running: >-
    0.5*((xb - (-1 + 2*t/4.4))^2 + (zb - (1 - 0.3*sin(2*pi*t)))^2 + (xf - (-1 + 2*t/4.4))^2
    + zf^2 + (vxb - 2/4.4)^2 + (vzb + 0.6*pi*cos(2*pi*t))^2 + (vxf - 2/4.4)^2 + vzf^2)
    + 0.5*0.001*((F - m1*g)^2 + tau^2)
