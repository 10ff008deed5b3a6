# Cart-pole swing-up: a cart (mc) on a rail with a pole (point mass mp at length l) hanging
# down; push the cart with F so the pole ends upright at rest, the cart back where it started,
# in 2 s with the least effort. th is the pole's angle from hanging straight down.
name: cartpole
model:
  states: {x: [-2, 2], th: null, v: null, w: null}
  inputs: {F: [-30, 30]}
  params: {mc: 1.0, mp: 0.3, l: 0.5, g: 9.81}
  defs:
    s: "sin(th)"
    c: "cos(th)"
    den: "mc + mp*s^2"
    acc: "(F + mp*s*(l*w^2 + g*c))/den"                       # cart acceleration
    alpha: "-(F*c + mp*l*w^2*c*s + (mc + mp)*g*s)/(l*den)"    # pole angular acceleration
  modes:
    move:
      dynamics: {x: v, th: w, v: acc, w: alpha}
  drawing:
    points:
      cart: [x, "0"]
      tip: ["x + l*sin(th)", "-l*cos(th)"]
    links: [[cart, tip]]
    ground: null
sequence:
  - {mode: move, knots: 40, duration: 2.0}
initial: {x: 0, th: 0, v: 0, w: 0}
final: {x: 0, th: pi, v: 0, w: 0}
cost: {running: "F^2"}
