"""PFC-O controller design from an identified ARX model (pure numerics): state space (eq 35), PFC gains
(eq 15-19, 30), observer (eq 20, 33), closed-loop stability (eq 22-23) and the gain bank's register values.

:mod:`statespace`, :mod:`pfc`, :mod:`horizon` (the paper's search for n), :mod:`observer`,
:mod:`stability`, :mod:`response` (linear closed-loop step); :mod:`design` combines them into one checked
:class:`~bench.design.design.Design` (or refuses it, saying why); :mod:`registers` is the host's one
gain-bank codec (design <-> the protocol's raw register values); :mod:`laws` names the two control laws.
Arrays and dataclasses in and out: downloading to a board is :mod:`bench.workflows.design`'s, the design
report :mod:`bench.report.design`'s.
"""
