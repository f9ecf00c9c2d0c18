"""The sediment-channel case family (dissertation chapters 4-5): open-channel transport over a
mobile bed.

* ``channel``: the case's set-up (case table rows, the driving gradient, the bed: lattice or
  poured) and its run-time diagnostics (u_b, C_f, q*);
* ``quadrant``: the quadrant analysis of the near-bed Reynolds stress and its link to the
  particle flux (chapter 5);
* ``sensitivity``: the parameter-sensitivity driver (friction, restitution, stiffness) from a
  saved state.

They reach the generic engines only through the public builder and run loop.
"""
