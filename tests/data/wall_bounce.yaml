# Two phases joined by a jump: a double integrator pushed from rest at x = 0 hits a wall at
# x = 1 at t = 1 (guard 1 - x), bounces (v+ = -e v-), and must be back at rest at x = 0 at t = 2;
# min ∫u². Closed form (two min-energy cubics coupled through the impact velocity w):
#   J(w) = 4(1 + e²) w² - 12(1 + e) w + 24,  w* = 1.5 (1 + e)/(1 + e²),
#   J* = 24 - 9 (1 + e)²/(1 + e²);  e = 0.5: w* = 1.8, J* = 7.8
name: wall_bounce
model:
  states: [x, v]
  inputs: [u]
  params: {e: 0.5}
  guards: {wall: "1 - x"}
  modes:
    out:
      dynamics: {x: v, v: u}
    back:
      dynamics: {x: v, v: u}
  transitions:
    - {from: out, to: back, guard: wall, jump: {v: "-e*v"}}
sequence:
  - {mode: out, knots: 20, duration: 1.0}
  - {mode: back, knots: 20, duration: 1.0}
initial: {x: 0, v: 0}
final: {x: 0, v: 0}
cost: {running: "u^2"}
solver: {print_level: 0}
