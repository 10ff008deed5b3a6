# Scalar LQ: x' = u, x(0) = 1, min ∫_0^1 (x² + u²) dt, free end.
# Riccati P = tanh(T - t): J* = tanh(1), x(1) = 1/cosh(1). Smooth, non-polynomial: shows each
# scheme's order of accuracy.
name: lq_decay
model:
  states: [x]
  inputs: [u]
  modes:
    run:
      dynamics: {x: u}
sequence:
  - {mode: run, knots: 10, duration: 1.0}
initial: {x: 1}
cost: {running: "x^2 + u^2"}
solver: {print_level: 0, tol: 1e-12}
