"""Stage 2, the physics in CasADi: the arm's rigid-body dynamics, contact, the object, as ODE models.

Modules: :mod:`.ode_model` (the model contract), :mod:`.rigid_body` (symbolic
RNEA/ABA), :mod:`.arm` (the arm's ODE model and fast numeric dynamics),
:mod:`.contact` (capsule-polygon contact), :mod:`.object_model` (the object
on the table), :mod:`.signals` (named layouts of the models' outputs).
"""
