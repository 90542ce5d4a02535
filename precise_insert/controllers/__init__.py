"""Controllers as Drake LeafSystems, and their analysis.

Modules (imported lazily by the caller; nothing heavy here):

- :mod:`.impedance`: Cartesian impedance (seed 002 eq 5), ``add_cartesian_impedance_controller``.
- :mod:`.hybrid`: hybrid force/impedance (seed 004 §IV-A),
  ``add_hybrid_force_impedance_controller``.
- :mod:`.admittance`: stage admittance, ``add_stage_admittance_controller``.
- :mod:`.blend`: nominal controller + decaying blend (seed 002 eqs 7–8).
- :mod:`.discrete_actions`: the five stage actions of seed 000 with K = e^r
  (``DiscreteActionSet`` table, ``DiscreteActionSystem`` LeafSystem).
- :mod:`.skills`: approach / slide / pivot / push, monitors and sequencer (seed 003).
- :mod:`.allocation`: OSQP torque allocation.
- :mod:`.wiring`: ``add_default_controller`` for a station and a scenario.
- :mod:`.analysis`: sampled-data loop analysis of each controller on its scenario
  (:mod:`.analysis_model`, :mod:`.analysis_linearize`, :mod:`.analysis_sampled`,
  :mod:`.analysis_loop`, :mod:`.analysis_result`), robust design
  (:mod:`.analysis_design`), checks against the simulation (:mod:`.analysis_validate`).
- :mod:`.contact_stiffness`: contact stiffness identified from the station simulation.
"""
