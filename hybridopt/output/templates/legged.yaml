# A one-legged hopper makes one hop of 0.5 m forward, from rest to rest, with the least effort.
# It uses the built-in model `hopper` (see `hybridopt models hopper`): a body and a foot on a
# telescoping leg pushed by F along it and tau across it. In `stance` the foot is planted (the
# guard foot: zf is held at 0), in `flight` both masses fly; landing (flight -> stance) stops
# the foot, lift-off (stance -> flight) happens when the optimizer chooses.
#
#   hybridopt solve FILE              writes results/<name>/: solution.csv, summary.json, solution.png
#   hybridopt report results/<name>   the HTML page: summary, time series, x–z view with a slider

model: hopper
params: {mu: 1.0}                         # overrides of the model's defaults (m1 m2 g lmin lmax mu)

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
