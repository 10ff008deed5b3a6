# The one-legged hopper (body m1 = 5, foot m2 = 1, friction mu = 1) as a contact model: a
# periodic gait advancing 0.5 m every 0.8 s with minimum effort. No mode sequence is given:
# the complementarity constraints decide when the foot is on the ground. The schedule found
# (summary.json: contact_schedule) can seed configs/hopper.yaml-style hybrid solves with
# `hybridopt schedule results/hopper_contact_implicit/summary.json`.
name: hopper_contact_implicit
model: hopper_contact
method: contact-implicit
horizon: {knots: 40, duration: 0.8}
initial: {xb: 0, zb: 1.1, xf: 0, zf: 0.1}
periodic: {xb: 0.5, xf: 0.5, zb: 0, zf: 0, vxb: 0, vzb: 0, vxf: 0, vzf: 0}
complementarity: {strategy: penalty, weight: 1000}
cost:
  running: "1e-3*(F^2 + tau^2)"
