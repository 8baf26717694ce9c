# FMUEnv over the test suite's damped pendulum (docs/rl.md): FMUEnv(config="docs/examples/pendulum_env.yaml")
# after building the FMU with
#   python -m pythonfmu build -f tests/fmus/quadcosim_test_pendulum.py -d build/pendulum --handle-state
# Every episode restores the state saved after the first initialisation (fmi2SetFMUstate: theta0, omega0
# and max_substep are the base start values, fixed parameters that cannot change without a reset) and then
# sets the tunable damping it draws; info["fmu_reset"] says "restore".
fmu: ../../build/pendulum/Pendulum.fmu   # relative to this file
step_size: 0.01
steps_per_action: 5
episode_time: 2.0
actions:
  - {name: u, low: -5.0, high: 5.0, normalized: true}
observations: [theta, {name: omega, low: -50, high: 50}]
base_start_values:             # every episode, and the saved state
  max_substep: 0.005
  theta0: 0.2
  omega0: 0.0
start_values:                  # drawn per episode from env.np_random (tunable: set after the restore)
  damping: {uniform: [0.05, 0.2]}
reward:                        # constant - sum w (obs - target)^2 - sum w a^2
  constant: 1.0
  observations: {theta: {target: 0.3, weight: 2.0}, omega: {weight: 0.01}}
  actions: {u: 0.001}
termination:                   # terminated when an observation leaves its interval
  bounds: {theta: [-1.0, 1.5]}
  penalty: 10.0
