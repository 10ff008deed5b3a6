# x: 0 -> 1 in 1 s, rest to rest, min ∫u²: J = 12 (u = 6 - 12 t)
name: block_move
model:
  states: [x, v]
  inputs: [u]
  modes:
    move:
      dynamics: {x: v, v: u}
sequence:
  - {mode: move, knots: 20, duration: 1.0}
initial: {x: 0, v: 0}
final: {x: 1, v: 0}
cost: {running: "u^2"}
solver: {print_level: 0}
