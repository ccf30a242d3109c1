"""The joint operator stack's positions (`usdrig:order`), shared by the parts and the builder.

A part's rig hook picks where each operator it makes sits in the stack (the head's FK
driver after the neck spline, a foot's ball orientation beside the leg's IK) and the
builder authors the number; the evaluator only sorts by what is authored. Living below
both, this vocabulary lets parts name a stack position without importing the builder
that calls them. The schema's UsdrigOperator doc string describes the same positions.
"""

FK_ORDER = 100  # FK drivers: every joint starts from its control
IK_ORDER = 200  # two-bone and spline IK, and FK drivers blended with them (IK ball orientation)
POST_IK_ORDER = 250  # FK drivers over a spline's result (the head over the neck)
TWIST_ORDER = 300  # twist distribution, after every rotation its sources take
