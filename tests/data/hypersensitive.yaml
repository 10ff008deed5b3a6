# The hyper-sensitive problem in its linear form (dymos example): x' = -x + u,
# min ½∫(x² + u²) dt on [0, 10], x(0) = 1.5, x(10) = 1. Closed form J* = 1.6730940 (the
# solution is a e^{√2 t} + b e^{-√2 t}: boundary layers at both ends, flat in between).
name: hypersensitive
model:
  states: [x]
  inputs: [u]
  modes:
    run:
      dynamics: {x: "-x + u"}
sequence:
  - {mode: run, knots: 20, duration: 10.0}
initial: {x: 1.5}
final: {x: 1}
cost: {running: "0.5*(x^2 + u^2)"}
solver: {print_level: 0, tol: 1e-12}
output: {plot: false}
