"""Stage 4, coupling the arm and the object: co-simulation, model exchange, and the monolithic reference.

Modules: :mod:`.coupling` (fixed-step co-simulation, Gauss-Seidel or Jacobi,
with the impulse coupling), :mod:`.error_control` (the coupling refined inside the period where
step doubling says it errs, with rollback), :mod:`.model_exchange` (two ME FMUs as one ODE),
:mod:`.monolithic` (the CasADi models integrated in-process, no FMUs).
"""
