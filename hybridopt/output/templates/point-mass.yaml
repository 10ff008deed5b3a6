# A point mass pushed from rest to rest by one metre in one second with the least effort.
# The answer is known in closed form: u(t) = 6 - 12 t, cost J = ∫ u² dt = 12.
#
#   hybridopt check FILE      validate it and see the NLP it builds
#   hybridopt solve FILE      solve it; results go to results/<file name>/
#   hybridopt report DIR      an HTML page of the result (open it in a browser)
#
# Without `name:` the problem is named after this file, and so is its output directory.

model:                          # an inline model (or `model: NAME`, see `hybridopt models`)
  states: [x, v]                # position [m], velocity [m/s]; a mapping name -> [lo, hi] bounds them
  inputs: {u: [-10, 10]}        # the force per unit mass [m/s²], bounded; null = unbounded side
  modes:
    move:                       # one continuous mode: ẋ = v, v̇ = u
      dynamics: {x: v, v: u}

sequence:                       # the mode sequence: one phase per entry
  - mode: move
    knots: 20                   # 20 intervals, so 21 rows in solution.csv
    duration: 1.0               # fixed; [lo, hi] makes it a decision variable

initial: {x: 0, v: 0}           # a number fixes a state; [lo, hi] bounds it; absent = free
final: {x: 1, v: 0}

cost:
  running: "u^2"                # integrated over time; also `terminal:` and `time:`

# constraints:                  # path constraints, kept at every knot, e.g.
#   - "v <= 1.6"
transcription: {scheme: hermite-simpson}   # or trapezoidal, radau (with degree: 3)
