"""A Hunt-Crossley surface's contact law, realised in MuJoCo's constraint solver with the damping implicit.

The scene states a Hunt-Crossley surface (:class:`exoframe.kinds.scene.Table` and the other obstacles,
``contact_stiffness_n_m`` K with ``contact_dissipation_s_m`` alpha) by its normal force over the penetration ``x``
(m) and its rate (m/s), never pulling: ``F = K x + c dx/dt`` with ``c = alpha K x``. MuJoCo's ``solref``/``solimp``
cannot state that law: the impedance ``d(r)`` scales the stiffness by ``d^2 / (1 - d)`` and the damping by
``d / (1 - d)`` together, so a damping proportional to ``x`` brings a spring in ``x^3``. MuJoCo's soft contact
solves, per normal row, ``f = D (aref - a1)`` (``D = 1 / R``, ``a1`` the row's constrained acceleration away from
the surface, ``f >= 0`` enforced by the cone). After ``mj_step1`` has built the rows, this module sets, for every
contact of such a surface,

    D = c h,    aref = (K x + c dx/dt) / (c h)        (h: the timestep),

so that ``f = K x + c (dx/dt - h a1) = K x + c dx/dt_next``: the damper acts on the rate at the end of the step,
as in an implicit integrator. MuJoCo's own reference acceleration takes the rate at the start of the step, an
explicit damper, which reverses the penetration rate in one step once ``h c A`` is above 1 (``A`` the contact's
inverse inertia, 0.4-0.8 1/kg at the Panda's fingers): ``c`` above 1250-2500 N s/m at 1 ms, which the
experiment's surface (3e4 N/m, 667 s/m) reaches at 0.1 mm. The spring term stays explicit (``h^2 K A`` is 0.02 for
3e4 N/m). The contact force is still MuJoCo's (``efc_force``, ``mj_contactForce``). The friction rows are the
pair's (:mod:`exoframe_mujoco.model`).

**Friction couples to this row.** In MuJoCo's elliptic cone a sliding contact is in the cone's middle zone, whose
normal force is ``D / (1 + mu^2) ((aref - a1) + T)`` with ``T = mu_f |a_t - aref_t|``, ``aref_t = -v_t / h``
(:func:`~exoframe_mujoco.model.friction_reference`): a slip of 1 cm/s adds ``D mu_f 10 m/s^2``. With MuJoCo's
``D = d / ((1 - d) A_hat)`` (0.025 kg at ``d = 0.01``) that is 0.1 N; with the implicit ``D = c h`` (5 kg at 8 N on
a finger) tens of N, which lift the sliding finger. Kelvin-Voigt surfaces (``contact_damping_n_s_m``) are left to
MuJoCo's ``solref`` for that reason (:func:`~exoframe_mujoco.model.spring_contact`); ``docs/control.md``
("MuJoCo") gives the contact experiment's figures on both laws.
"""

from __future__ import annotations

import numpy as np

#: the inverse regulariser (kg) of a row with no damping at all (Hunt-Crossley at zero penetration): a force of
#: ``K x - 1e-9 kg a1``, the spring alone
_D_FLOOR_KG = 1e-9


class SurfaceContactLaw:
    """The per-step override of the normal rows of Hunt-Crossley surfaces' contacts (see the module).

    Args:
        ngeom: the compiled model's geom count.
        laws: ``{geom id: (K N/m, alpha s/m)}`` of the Hunt-Crossley obstacles' geoms.
        timestep_s: MuJoCo's timestep ``h``, s.
    """

    def __init__(self, ngeom: int, laws: dict[int, tuple[float, float]], timestep_s: float) -> None:
        self.stiffness_n_m = np.zeros(ngeom)
        self.dissipation_s_m = np.zeros(ngeom)
        for g, (k, alpha) in laws.items():
            self.stiffness_n_m[g], self.dissipation_s_m[g] = k, alpha
        self.timestep_s = float(timestep_s)

    def apply(self, d) -> None:
        """Set the normal rows of ``d``'s Hunt-Crossley contacts (call between ``mj_step1`` and ``mj_step2``)."""
        ncon = d.ncon
        if ncon == 0:
            return
        contacts = d.contact
        geom, adr = contacts.geom, contacts.efc_address
        pos, vel, dd, rr, aref = d.efc_pos, d.efc_vel, d.efc_D, d.efc_R, d.efc_aref
        kk, aa, h = self.stiffness_n_m, self.dissipation_s_m, self.timestep_s
        for i in range(ncon):
            g = geom[i][0]
            k = kk[g]
            if k == 0.0:
                g = geom[i][1]
                k = kk[g]
                if k == 0.0:  # not a Hunt-Crossley surface's contact
                    continue
            r = adr[i]
            x = -pos[r]  # penetration, m
            if x <= 0.0:  # within a margin, not touching: no force
                dd[r] = _D_FLOOR_KG
                rr[r] = 1.0 / _D_FLOOR_KG
                aref[r] = 0.0
                continue
            c = aa[g] * k * x  # the damper's coefficient at this penetration, N s/m
            d_row = c * h + _D_FLOOR_KG
            dd[r] = d_row
            rr[r] = 1.0 / d_row
            aref[r] = (k * x - c * vel[r]) / d_row  # efc_vel: the rate away from the surface, -dx/dt


def surface_contact_law(m, obstacles, geom_names: list[str], timestep_s: float) -> SurfaceContactLaw | None:
    """The :class:`SurfaceContactLaw` of the compiled model ``m`` for the scene's ``obstacles`` (in the order of
    :func:`exoframe_mujoco.model.add_obstacles`, whose geom names are ``geom_names``); None when none is a
    Hunt-Crossley surface (``contact_dissipation_s_m``)."""
    import mujoco

    laws = {}
    for ob, name in zip(obstacles, geom_names):
        if ob.contact_dissipation_s_m is not None:
            g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
            laws[g] = (float(ob.contact_stiffness_n_m), float(ob.contact_dissipation_s_m))
    return SurfaceContactLaw(m.ngeom, laws, timestep_s) if laws else None
