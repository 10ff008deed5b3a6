# Acrobot swing-up (Spong; parameters of Tedrake's Underactuated Robotics): two links, the
# torque u at the elbow only. q1 = 0 hangs down; from rest hanging to rest upright (q1 = pi)
# in 4 s with the least effort. The upright is unstable (the linearization's fastest mode
# there grows at about 4.6 1/s), so an open-loop replay of a correct plan drifts away at the end.
# M(q) q'' = tau_g(q) - C(q, q') q' + [0; u], inverted in closed form (2 x 2).
name: acrobot
model:
  states: [q1, q2, dq1, dq2]
  inputs: {u: [-20, 20]}
  params: {m1: 1.0, m2: 1.0, l1: 1.0, lc1: 0.5, lc2: 1.0, I1: 0.333, I2: 1.33, g: 9.8}
  modes:
    swing:
      dynamics:
        q1: dq1
        q2: dq2
        dq1: "(I2*(-m1*g*lc1*sin(q1) - m2*g*(l1*sin(q1) + lc2*sin(q1 + q2)) + 2*m2*l1*lc2*sin(q2)*dq1*dq2 + m2*l1*lc2*sin(q2)*dq2^2) - (I2 + m2*l1*lc2*cos(q2))*(-m2*g*lc2*sin(q1 + q2) + u - m2*l1*lc2*sin(q2)*dq1^2))/((I1 + I2 + m2*l1^2 + 2*m2*l1*lc2*cos(q2))*I2 - (I2 + m2*l1*lc2*cos(q2))^2)"
        dq2: "((I1 + I2 + m2*l1^2 + 2*m2*l1*lc2*cos(q2))*(-m2*g*lc2*sin(q1 + q2) + u - m2*l1*lc2*sin(q2)*dq1^2) - (I2 + m2*l1*lc2*cos(q2))*(-m1*g*lc1*sin(q1) - m2*g*(l1*sin(q1) + lc2*sin(q1 + q2)) + 2*m2*l1*lc2*sin(q2)*dq1*dq2 + m2*l1*lc2*sin(q2)*dq2^2))/((I1 + I2 + m2*l1^2 + 2*m2*l1*lc2*cos(q2))*I2 - (I2 + m2*l1*lc2*cos(q2))^2)"
sequence:
  - {mode: swing, knots: 120, duration: 4.0}
transcription: {scheme: hermite-simpson}
initial: {q1: 0, q2: 0, dq1: 0, dq2: 0}
final: {q1: 3.141592653589793, q2: 0, dq1: 0, dq2: 0}
cost: {running: "u^2"}
solver: {print_level: 0, tol: 1e-10}
output: {plot: false}
