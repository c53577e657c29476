"""Dynamic identification of the Orthoglide (docs/identification.md): the model linear in its
parameters (model), the excitation program (excite), the least-squares estimate from a log
(estimate)."""
