"""Validation of the Gibbs-Appell model against independent multibody engines.

Both engines are optional (``pip install pp3rss[validate]``) and imported lazily:

- :mod:`pp3rss.validate.pinocchio_engine`: tree (each leg cut at B_i) + loop-closure constraints;
  actuator forces from RNEA projected through the loop-closure Jacobian (exact, no integration).
- :mod:`pp3rss.validate.exudyn_engine`: the full closed-loop mechanism with hard index-3
  constraints, actuators prescribed along the motion, forces read as Lagrange multipliers.
"""
