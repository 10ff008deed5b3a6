# The spring-loaded inverted pendulum (SLIP) running from apex to apex at 5 m/s: flight, stance
# on a massless spring leg, flight. The guards are the natural ones — touchdown when the foot,
# held at the touchdown angle th, reaches the ground; lift-off when the leg is back at its rest
# length — and each is kept >= 0 only in the mode it leaves (its domain). The touchdown angle is
# free; the apex height comes back (periodic z) and the stride is a free periodic offset.
name: slip_run
model:
  states: {x: null, z: [0, null], vx: null, vz: null, th: [-0.8, 0.8], xf: null}
  params: {m: 80.0, k: 16000.0, l0: 1.0, g: 9.81}
  defs:
    len: "sqrt((x - xf)^2 + z^2)"          # leg length in stance (foot at xf on the ground)
    push: "k*(l0 - len)/(m*len)"          # spring force along the leg, per unit mass and length
    air: "max(0, sign(z - l0*cos(th)))"   # for the drawing: 1 while the foot is off the ground
  guards:
    touchdown: "z - l0*cos(th)"           # height of the foot (at the leg's rest length)
    liftoff: "l0 - len"                   # spring compression
  modes:
    flight:
      dynamics: {x: vx, z: vz, vx: "0", vz: "-g", th: "0", xf: "0"}
    stance:
      dynamics: {x: vx, z: vz, vx: "push*(x - xf)", vz: "push*z - g", th: "0", xf: "0"}
  transitions:
    - {from: flight, to: stance, guard: touchdown, jump: {xf: "x + l0*sin(th)"}}
    - {from: stance, to: flight, guard: liftoff}
  drawing:
    points:
      hip: [x, z]
      foot: ["xf + air*(x + l0*sin(th) - xf)", "max(0, z - l0*cos(th))"]
    links: [[hip, foot]]
    ground: 0
sequence:
  - {mode: flight, knots: 10, duration: [0.02, 0.5]}
  - {mode: stance, knots: 20, duration: [0.05, 0.5]}
  - {mode: flight, knots: 10, duration: [0.02, 0.5]}
initial: {x: 0, z: 1.05, vx: 5.0, vz: 0, xf: 0}
final: {vz: 0}
periodic: {states: [x, z], offset: {x: free}}
