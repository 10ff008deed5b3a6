# A one-legged hopper makes one hop of 0.5 m forward, from rest to rest, with the least effort.
# It uses the built-in mechanical model `hopper_mech` (see `hybridopt models hopper_mech`): a body
# and a foot on a telescoping leg pushed by F along it and tau across it, described once as
# masses, forces and a foot contact. hybridopt derives each mode from its contact set: in
# `stance` the foot is held on the ground and the ground's force on it (foot.normal,
# foot.tangent in solution.csv) stays inside the friction cone; in `flight` both masses fly;
# landing is a plastic impact that stops the foot, lift-off happens when the optimizer chooses.
#
#   hybridopt solve FILE              writes results/<name>/: solution.csv, summary.json, solution.png
#   hybridopt report results/<name>   the HTML page: summary, time series, x–z view with a slider

model: hopper_mech
params: {mu: 1.0}                         # overrides of the model's defaults (see hybridopt models hopper_mech)

transcription: {scheme: trapezoidal, knots: 12}   # 12 intervals per phase unless a phase says otherwise

sequence:                                  # stance, one flight, stance again
  - {mode: stance, duration: [0.2, 0.5]}   # durations [lo, hi] are decision variables
  - {mode: flight, duration: [0.25, 0.5]}
  - {mode: stance, duration: [0.2, 0.5]}

# a sequence that starts in stance must fix the foot's velocity (no landing jump stops it)
initial: {xb: 0, zb: 1, xf: 0, zf: 0, vxb: 0, vzb: 0, vxf: 0, vzf: 0}
final: {xb: 0.5, zb: 1, xf: 0.5, zf: 0, vxb: 0, vzb: 0, vxf: 0, vzf: 0}

cost:
  running: "F^2 + tau^2"

# constraints:                             # e.g. keep the body high in flight only
#   - {expr: "zb >= 0.9", modes: [flight]}
output: {animate: true}                    # also animation.gif; `report: true` writes report.html
