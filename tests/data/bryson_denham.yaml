# Bryson-Denham, l = 1/9: x'' = u, x(0) = 0, v(0) = 1, x(1) = 0, v(1) = -1, x <= l,
# min ½∫u²: J = 4/(9 l) = 4
name: bryson_denham
model:
  states: [x, v]
  inputs: [u]
  params: {l: 0.1111111111111111}
  modes:
    move:
      dynamics: {x: v, v: u}
sequence:
  - {mode: move, knots: 40, duration: 1.0}
initial: {x: 0, v: 1}
final: {x: 0, v: -1}
constraints: ["x <= l"]
cost: {running: "0.5*u^2"}
solver: {print_level: 0}
