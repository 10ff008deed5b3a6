# Closing the loop on the compass-gait walk over several steps: `hybridopt track` solves the
# one-step gait of configs/compass_gait.yaml (the walker, its heel strike with the leg swap, the
# stride and step time free, 0.3 m/s on average), repeats it ten times (`tracking.cycles`), and
# stabilizes it with hybrid TVLQR on the hip torque from a start pushed 0.1 rad/s faster on the
# stance leg and 0.05 rad back on the swing leg. At each of the nine heel strikes between the
# steps the cost-to-go is mapped through the saltation matrix of the strike (the guard is the
# swing foot's height); the plant strikes when its own swing foot reaches the ground, early or
# late, and the controller then follows the next step's reference. `saltation: false` (or the
# `naive` block of summary.json) shows the same loop with the jump's Jacobian alone.
name: compass_gait_track
model:
  states: {xs: null, th1: [-1, 1], th2: [-1, 1], w1: [-5, 5], w2: [-5, 5]}
  inputs: {u: [-20, 20]}
  params: {a: 0.5, b: 0.5, mH: 10.0, m: 5.0, g: 9.81, l: "a + b", speed: 0.3}
  defs:
    c12: "cos(th1 + th2)"
    s12: "sin(th1 + th2)"
    M11: "mH*l^2 + m*a^2 + m*l^2"       # mass matrix M(q)
    M12: "m*l*b*c12"
    M22: "m*b^2"
    K: "mH*l + m*a + m*l"
    r1: "m*l*b*s12*w2^2 + g*K*sin(th1) + u"   # generalized forces (u: hip torque) minus Coriolis
    r2: "m*l*b*s12*w1^2 - g*m*b*sin(th2) + u"
    det: "M11*M22 - M12^2"
    # heel strike: angular momentum about the new stance foot (whole walker) and about the
    # hip (the leg that lifts off) are conserved; the legs swap roles
    HO: "-M11*w1 + m*l*b*c12*(w1 - w2) + m*b^2*w2"
    Px: "K*w1*cos(th1) + m*b*w2*cos(th2)"
    Pz: "-K*w1*sin(th1) + m*b*w2*sin(th2)"
    Fx: "l*(sin(th1) + sin(th2))"
    Fz: "l*(cos(th1) - cos(th2))"
    HF: "HO - (Fx*Pz - Fz*Px)"
    Hh: "m*a*b*w1"
    A11: "-M11 + m*l*b*c12"
    A12: "m*b^2 - m*l*b*c12"
    A21: "m*b*l*c12"
    detA: "A11*M22 - A12*A21"
  guards:
    # heel strike: the swing foot reaches the ground ahead of the stance foot (the mid-swing
    # scuff a rigid leg must make, where th1 + th2 < 0, is not a strike)
    strike: "max(th2 - th1, -(th1 + th2))"
  modes:
    step:
      dynamics: {xs: "0", th1: w1, th2: w2, w1: "(M22*r1 - M12*r2)/det", w2: "(M11*r2 - M12*r1)/det"}
  transitions:
    - from: step
      to: step
      guard: strike
      jump: {xs: "xs + Fx", th1: "-th2", th2: "-th1", w1: "(M22*HF - A12*Hh)/detA",
             w2: "(A11*Hh - A21*HF)/detA"}
  drawing:
    points:
      foot: [xs, "0"]
      hip: ["xs + l*sin(th1)", "l*cos(th1)"]
      swing_foot: ["xs + Fx", Fz]
    links: [[foot, hip], [hip, swing_foot]]
    ground: 0
sequence:
  - {mode: step, knots: 30, duration: [0.4, 1.2]}
initial: {xs: 0}
final: {th1: [0.05, 0.8]}        # the step ends with the hip ahead of the stance foot
periodic: {states: all, offset: {xs: free}, jump: true}
cost:
  running: "u^2"
  terminal: "1e4*(offset.xs - speed*T)^2"
guess: {simulate: {initial: {th1: -0.2, th2: -0.2, w1: 1.0, w2: -0.4}}}
tracking:
  reference: trajectory
  cycles: 10
  perturb: {w1: 0.1, th2: -0.05}
  Q: {xs: 0, th1: 10, th2: 10, w1: 1, w2: 1}   # xs (where the stance foot is) is not tracked
  Qf: {xs: 0, th1: 10, th2: 10, w1: 1, w2: 1}
  R: 1
  duration: 7.59                    # ends 30 ms before the tenth step's heel strike
  dt: 0.005
  saltation: true
