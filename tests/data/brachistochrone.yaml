# The dymos brachistochrone: (0, 10) -> (10, 5) from rest, g = 9.80665, min T: T = 1.8016
name: brachistochrone
model:
  states: {x: [0, 10], y: [0, 10], v: [0, null]}
  inputs: {theta: [0.01, 3.13]}
  params: {g: 9.80665}
  modes:
    slide:
      dynamics: {x: "v*sin(theta)", y: "-v*cos(theta)", v: "g*cos(theta)"}
sequence:
  - {mode: slide, knots: 20, duration: [0.5, 10]}
initial: {x: 0, y: 10, v: 0}
final: {x: 10, y: 5}
cost: {time: 1}
solver: {print_level: 0}
