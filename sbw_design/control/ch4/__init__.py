"""Chapter 4 of the thesis: shift-operator fault-tolerant control of the SbW front wheel.

* :mod:`.atskf` -- adaptive two-stage Kalman filter for actuator effectiveness, hypothesis test,
  one-step disturbance estimate (§4.3.1, (4-8)…(4-27), (4-43)…(4-45));
* :mod:`.fdi_mpc` -- FDI-based reconfigurable constrained MPC (§4.3.2…§4.3.4), on the condensed
  QP of :mod:`mpc_qp.chapter4`;
* :mod:`.smpc` -- discrete sliding-mode predictive control (§4.4.1…§4.4.3, (4-57)…(4-69),
  (4-91)…(4-93)) with the move found by a swarm or by the exact QP;
* :mod:`.pso` -- the seeded swarm optimisers compared in §4.4.4 (chaotic PSO (4-89)/(4-90),
  inertia PSO, CLPSO, HCLPSO, DE).

Design note: docs/chapter4.md.
"""
