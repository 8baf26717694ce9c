# A system of two FMUs and two blocks: the native plant FMU flown by the native PD controller FMU to (1, 1),
# the closed loop of scenarios/paper/step_xy.yaml written as a system (the schema: scenarios/README.md).
# Build the FMUs first (into the checkout's build/):
#   quadcosim build-fmu --native
#   quadcosim build-controller-fmu --native
# then: quadcosim check scenarios/systems/quadrotor_pd_fmus.yaml; quadcosim run scenarios/systems/quadrotor_pd_fmus.yaml
kind: system
name: quadrotor_pd_fmus
description: >-
  Native plant FMU and native PD FMU (the paper's gains) connected by name, setpoint blocks for x_des and
  y_des; Gauss-Seidel in the file's order: the controller from the plant's outputs at t, then the plant.
step: 0.001
stop_time: 10.0
components:
  x_des: {block: constant, config: {value: 1.0}}
  y_des: {block: constant, config: {value: 1.0}}
  pd:
    fmu: ../../build/PDControllerNative.fmu
    parameters: {sample_period: 0.001}
  plant:
    fmu: ../../build/PlanarQuadrotorNative.fmu
    parameters: {m: 0.18, g: 9.8, L: 0.086, J: 2.5e-4}
connections:
  - x_des.y -> pd.x_des
  - y_des.y -> pd.y_des
  - plant.x -> pd.x
  - plant.y -> pd.y
  - plant.phi -> pd.phi
  - plant.vx -> pd.vx
  - plant.vy -> pd.vy
  - plant.omega -> pd.omega
  - pd.u1 -> plant.u1
  - pd.u2 -> plant.u2
record: [plant.x, plant.y, plant.phi, plant.vx, plant.vy, plant.omega, pd.u1, pd.u2, x_des.y, y_des.y]
metrics:
  - {signal: plant.x, reference: x_des.y}
  - {signal: plant.y, reference: y_des.y}
