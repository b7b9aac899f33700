"""The model layer: from a mechanism description to its dynamics in actuated
coordinates (thesis ch. 2).

``description`` (safe reading of URDF/YAML: tree, loops, transmissions;
``validation`` names the element of a malformed file) →
``mechanism`` (``load``, :class:`~prr_dyn.model.mechanism.Mechanism`: the
Pinocchio model and its loop constraints) → ``closure`` (Φ(q), K, the Newton
solve) → ``state`` (:class:`~prr_dyn.model.state.State`: T, Ṫ, H, C, G) →
``kinematics`` (task pose, task Jacobian) and ``properties`` (the property
suite of ``prr-dyn check``); ``backend`` chooses who answers ``mech.state``:
Pinocchio (``state``) or the compiled library of
:mod:`prr_dyn.symbolic.queries`, which this layer imports only lazily (the
symbolic layer depends on the model layer, never the reverse at import
time). Nothing here is specific to one mechanism.
"""
