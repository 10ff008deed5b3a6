# Dribbling a ball: a hand pushes it (u, an acceleration along z, bounded) from rest at 1 m,
# it bounces three times (restitution e = 0.8 loses energy at every impact, the push puts it
# back) and comes to rest at 1 m again, with the least effort. The optimum makes the two middle
# bounces nearly the same periodic bounce (0.885 s and 0.886 s long).
#
# `hybridopt track configs/ball_dribble_track.yaml` closes the loop over all the bounces from
# a start 5 cm low: the plant's impacts come EARLY (it hits the ground before the plan does),
# and the controller follows the reference extension of the mode the plant is in, so the early
# bounce gives no spike in the push.
name: ball_dribble_track
model:
  states: {z: [0, null], vz: [-20, 20]}
  inputs: {u: [-20, 20]}
  params: {g: 9.81, e: 0.8}
  guards: {ground: z}
  modes:
    flight: {dynamics: {z: vz, vz: "u - g"}}
  transitions:
    - {from: flight, to: flight, guard: ground, jump: {vz: "-e*vz"}}
sequence:
  - repeat: 4
    phases: [{mode: flight, knots: 20, duration: [0.2, 1.5]}]
transcription: {scheme: trapezoidal}
initial: {z: 1, vz: 0}
final: {z: 1, vz: 0}
cost: {running: "u^2"}
tracking:
  reference: trajectory
  perturb: {z: -0.05}        # 5 cm toward the ground: every impact comes early
  Q: {z: 10, vz: 1}
  R: 0.1
  duration: 3.2              # the 2.69 s plan, then half a second holding the ball at 1 m
  dt: 0.01
