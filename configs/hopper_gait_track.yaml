# A periodic hopping gait: one hop (stance, then flight to the next landing) that repeats itself
# 0.5 m further on — body and foot positions advance by 0.5 m, the body's height and velocity
# come back — with the least effort. The landing that closes the cycle zeroes the foot's
# velocity, so the next cycle starts where this one began, 0.5 m ahead.
#
# `hybridopt track configs/hopper_gait_track.yaml` solves one cycle, repeats it four times
# (`tracking.cycles`) and closes the loop over the four hops from a start 2 cm high and
# 0.1 m/s fast, with saltation matrices at the three landings between the cycles (and the
# lift-offs at their planned times). The run ends 20 ms before the fourth cycle's final landing.
name: hopper_gait_track
model: hopper
transcription: {scheme: trapezoidal, knots: 20}
sequence:
  - {mode: stance, duration: [0.2, 0.5]}
  - {mode: flight, duration: [0.25, 0.5]}
initial: {xb: 0, zb: 1, xf: 0, zf: 0, vxf: 0, vzf: 0}
periodic: {xb: 0.5, zb: 0, vxb: 0, vzb: 0, xf: 0.5, zf: 0}
cost:
  running: "F^2 + tau^2"
tracking:
  reference: trajectory
  cycles: 4
  perturb: {zb: 0.02, vxb: 0.1}
  Q: {xb: 30, zb: 30, xf: 30, zf: 30}
  R: 0.1
  duration: 1.78
  dt: 0.01
