"""Template: your own plant as kernels (copy into an importable module and edit).

A plant is four kernels with fixed signatures (``rotorlab.plants``). It reads its states from
the start of ``x`` (the engine appends the motor states after them) and writes the same
entries of ``xdot``. Bundle them as a ``rotorlab.plants.PlantModel`` and register it, in the
same module, so that a scenario selects it with ``[plant] model = "my-plant"`` (or
``"my_module:my-plant"``)::

    from rotorlab.plants import PlantModel, register_plant

    MODEL = register_plant(PlantModel("my-plant", ("z", "z_dot"), deriv, project, check,
                                      output, make_state, description="vertical point mass"))

(as the built-in plants do in their own modules). ``output`` writes the 12 entries of
``rotorlab.conventions.MEASUREMENT``; a plant that measures more names all its entries in
``PlantModel(..., measurement=(...))``, those 12 first, and a controller reads the others by
name (``BuildContext.measurement``).

Optional: ``PlantModel(..., specialise=fn)`` with ``fn(vp) -> {slot: kernel}`` binds other
kernels for runs whose packed vehicle parameters are the rows of ``vp`` (the rigid body binds a
derivative without drag code when no run has drag). The rules for every block family:
``docs/engine.md``.
"""

from __future__ import annotations

from rotorlab._jit import kernel
from rotorlab.plants.rigid_body import body_wrench
from rotorlab.vehicles.kernel import VP_G, VP_MASS

N_STATES = 2  # a vertical point mass: [z, ż]


@kernel
def deriv(t, x, f, d, vp, xdot):
    """m z̈ = Σ f_i + F_ext,z − m g (ignores attitude).

    ``f`` has 2 N + 2 entries: the N rotor thrusts [N], the N rotor speeds [rad/s], the
    rotors' angular momentum [N m s] and its rate [N m] (``rotorlab.conventions.
    ROTOR_INPUT_EXTRA``); ``body_wrench`` takes N from its length."""
    ft, _, _, _ = body_wrench(f, vp)
    xdot[0] = x[1]
    xdot[1] = (ft + d[5]) / vp[VP_MASS] - vp[VP_G]


@kernel
def project(x):
    return


@kernel
def check(x, vp):
    return 0


@kernel
def output(x, y):
    for i in range(12):
        y[i] = 0.0
    y[2] = x[0]
    y[5] = x[1]
