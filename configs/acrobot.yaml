# Acrobot swing-up: two links, the shoulder unactuated, a torque u at the elbow; from hanging
# down at rest to upright at rest in 4 s with the least effort. th1 is the first link's angle
# from hanging down, th2 the elbow angle (the second link relative to the first). Each link is
# a uniform rod of mass m and length l (the classic parameters of Spong's acrobot).
# The swing-up is strongly unstable open loop: the open-loop replay of the verification only
# stays on the plan with a fine, high-order transcription (Radau degree 5, 100 knots; with
# Hermite-Simpson and 40 knots it drifts off within a second).
name: acrobot
model:
  states: {th1: null, th2: null, w1: [-20, 20], w2: [-20, 20]}
  inputs: {u: [-20, 20]}
  params: {m1: 1.0, m2: 1.0, l1: 1.0, l2: 1.0, lc1: "l1/2", lc2: "l2/2", I1: "m1*l1^2/12",
           I2: "m2*l2^2/12", g: 9.81}
  defs:
    c2: "cos(th2)"
    s2: "sin(th2)"
    M11: "I1 + I2 + m1*lc1^2 + m2*(l1^2 + lc2^2 + 2*l1*lc2*c2)"
    M12: "I2 + m2*(lc2^2 + l1*lc2*c2)"
    M22: "I2 + m2*lc2^2"
    h1: "-m2*l1*lc2*s2*(2*w1*w2 + w2^2)"         # Coriolis and centrifugal terms
    h2: "m2*l1*lc2*s2*w1^2"
    G1: "(m1*lc1 + m2*l1)*g*sin(th1) + m2*lc2*g*sin(th1 + th2)"
    G2: "m2*lc2*g*sin(th1 + th2)"
    r1: "-h1 - G1"
    r2: "u - h2 - G2"
    det: "M11*M22 - M12^2"
  modes:
    swing:
      dynamics: {th1: w1, th2: w2, w1: "(M22*r1 - M12*r2)/det", w2: "(M11*r2 - M12*r1)/det"}
  drawing:
    points:
      shoulder: ["0", "0"]
      elbow: ["l1*sin(th1)", "-l1*cos(th1)"]
      hand: ["l1*sin(th1) + l2*sin(th1 + th2)", "-l1*cos(th1) - l2*cos(th1 + th2)"]
    links: [[shoulder, elbow], [elbow, hand]]
    ground: null
sequence:
  - {mode: swing, knots: 100, duration: 4.0}
transcription: {scheme: radau, degree: 5}
initial: {th1: 0, th2: 0, w1: 0, w2: 0}
final: {th1: pi, th2: 0, w1: 0, w2: 0}
cost: {running: "u^2"}
