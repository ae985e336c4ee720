"""A Hunt-Crossley surface's contact law, realised in MuJoCo's constraint solver with the damping implicit.

The scene states a Hunt-Crossley surface (:class:`exoframe.kinds.scene.Table` and the other obstacles:
``contact_stiffness_n_m`` K, ``contact_dissipation_s_m`` alpha, optionally ``contact_damping_n_s_m`` B) by its
normal force over the penetration ``x`` (m) and its rate (m/s), never pulling: ``F = K x + c dx/dt`` with
``c = B + alpha K x``. MuJoCo's ``solref``/``solimp`` cannot state that law: the impedance ``d(r)`` scales the
stiffness by ``d^2 / (1 - d)`` and the damping by ``d / (1 - d)`` together, so a damping proportional to ``x``
brings a spring in ``x^3``. MuJoCo's soft contact solves, per normal row, ``f = D (aref - a1)`` (``D = 1 / R``,
``a1`` the row's constrained acceleration away from the surface, ``f >= 0`` enforced by the cone). After
``mj_step1`` has built the rows, this module sets, for every contact of such a surface,

    D = c h,    aref = (K x + c dx/dt) / (c h)        (h: the timestep),

so that ``f = K x + c (dx/dt - h a1) = K x + c dx/dt_next``: the damper acts on the rate at the end of the step,
as in an implicit integrator. MuJoCo's own reference acceleration takes the rate at the start of the step, an
explicit damper, which reverses the penetration rate in one step once ``h c A`` is above 1 (``A`` the contact's
inverse inertia, 0.4-0.8 1/kg at the Panda's fingers): ``c`` above 1250-2500 N s/m at 1 ms, which the contact
experiment's surface (3e4 N/m, 667 s/m) reaches at 0.1 mm (tried: the explicit form chatters 0-43 N on a ball at
rest). The spring term stays explicit (``h^2 K A`` is 0.02 for 3e4 N/m). The contact force is still MuJoCo's
(``efc_force``, ``mj_contactForce``).

**The friction rows move with it.** MuJoCo's elliptic cone (``mj_constraintUpdate``) has three zones: separating
(no force), sticking (every row ``-D jar``, ``jar = a - aref``) and sliding, whose normal force is
``D0 / (1 + mu^2) ((aref_n - a_n) + mu_f |a_t - aref_t|)`` with only the normal row's ``D0``. Its zones keep the
force inside the friction cone because the friction rows' ``D`` is ``impratio`` times the normal's (MuJoCo sets
``R_t = R_n / impratio``). So the friction rows' ``D`` is scaled with the normal's (by ``c h / D0``), which keeps
that ratio, and their ``aref`` by the inverse, which keeps a sticking row's velocity force ``D aref``
(:func:`~exoframe_mujoco.model.friction_reference`) and the sliding zone's extra normal force
``D0 mu_f |aref_t|`` (``aref_t = -v_t / h``) at MuJoCo's own ``D0``. Without the scaling that extra force grows
with ``c h``: on a 2 kg body sliding at 67 mm/s on the 3e4 N/m, 250 s/m surface it carried 17.5 of the 19.6 N
weight, at 0.07 mm penetration instead of ``m g / K`` = 0.65 mm, and the Panda's sliding fingers lost the table.
MuJoCo's ``D0`` itself gives ``D0 mu_f v_t / h``: the pair's impedance (:data:`~exoframe_mujoco.model.
COMPLIANT_IMPEDANCE`) keeps it small.
"""

from __future__ import annotations

import numba as nb
import numpy as np

#: the inverse regulariser (kg) of a row with no damping at all (Hunt-Crossley at zero penetration): a force of
#: ``K x - 1e-9 kg a1``, the spring alone
_D_FLOOR_KG = 1e-9


_F1 = nb.types.Array(nb.float64, 1, "A")
_I1 = nb.types.Array(nb.int32, 1, "A")
_I2 = nb.types.Array(nb.int32, 2, "A")


@nb.njit(nb.void(nb.int64, _I2, _I1, _I1, _F1, _F1, _F1, _F1, _F1, _F1, _F1, _F1, nb.float64), cache=True,
         nogil=True, boundscheck=False)
def set_contact_rows(ncon, geom, adr, dim, pos, vel, dd, rr, aref, stiffness, damping, dissipation, h):
    """Set the rows of the Hunt-Crossley contacts among ``ncon`` (see the module): ``geom`` (ncon, 2), ``adr`` and
    ``dim`` (ncon,) from ``d.contact``; ``pos``, ``vel``, ``dd``, ``rr``, ``aref`` MuJoCo's ``efc_*`` (nefc,);
    ``stiffness`` (N/m), ``damping`` (N s/m), ``dissipation`` (s/m) per geom (stiffness 0: not such a surface);
    ``h`` the timestep, s."""
    for i in range(ncon):
        g = geom[i, 0]
        k = stiffness[g]
        if k == 0.0:
            g = geom[i, 1]
            k = stiffness[g]
            if k == 0.0:  # not a Hunt-Crossley surface's contact
                continue
        r = adr[i]
        n = dim[i]
        x = -pos[r]  # penetration, m
        if x <= 0.0:  # within a margin, not touching: no force on any row
            for j in range(n):
                dd[r + j] = _D_FLOOR_KG
                rr[r + j] = 1.0 / _D_FLOOR_KG
                aref[r + j] = 0.0
            continue
        c = damping[g] + dissipation[g] * k * x  # the damper's coefficient at this penetration, N s/m
        d_row = c * h + _D_FLOOR_KG
        scale = d_row / dd[r]  # the friction rows keep impratio's ratio to the normal and their D aref
        for j in range(1, n):
            dd[r + j] *= scale
            rr[r + j] = 1.0 / dd[r + j]
            aref[r + j] /= scale
        dd[r] = d_row
        rr[r] = 1.0 / d_row
        aref[r] = (k * x - c * vel[r]) / d_row  # efc_vel: the rate away from the surface, -dx/dt


class SurfaceContactLaw:
    """The per-step override of the normal rows of Hunt-Crossley surfaces' contacts (see the module).

    Args:
        ngeom: the compiled model's geom count.
        laws: ``{geom id: (K N/m, B N s/m, alpha s/m)}`` of the Hunt-Crossley obstacles' geoms.
        timestep_s: MuJoCo's timestep ``h``, s.
    """

    def __init__(self, ngeom: int, laws: dict[int, tuple[float, float, float]], timestep_s: float) -> None:
        self.stiffness_n_m = np.zeros(ngeom)
        self.damping_n_s_m = np.zeros(ngeom)
        self.dissipation_s_m = np.zeros(ngeom)
        for g, (k, b, alpha) in laws.items():
            self.stiffness_n_m[g], self.damping_n_s_m[g], self.dissipation_s_m[g] = k, b, alpha
        self.timestep_s = float(timestep_s)

    def apply(self, d) -> None:
        """Set the normal rows of ``d``'s Hunt-Crossley contacts (call between ``mj_step1`` and ``mj_step2``;
        the slave calls it only when there are contacts)."""
        contacts = d.contact
        set_contact_rows(d.ncon, contacts.geom, contacts.efc_address, contacts.dim, d.efc_pos, d.efc_vel, d.efc_D,
                         d.efc_R, d.efc_aref, self.stiffness_n_m, self.damping_n_s_m, self.dissipation_s_m,
                         self.timestep_s)


def surface_contact_law(m, obstacles, geom_names: list[str], timestep_s: float) -> SurfaceContactLaw | None:
    """The :class:`SurfaceContactLaw` of the compiled model ``m`` for the scene's ``obstacles`` (in the order of
    :func:`exoframe_mujoco.model.add_obstacles`, whose geom names are ``geom_names``); None when none is a
    Hunt-Crossley surface (``contact_dissipation_s_m``)."""
    import mujoco

    laws = {}
    for ob, name in zip(obstacles, geom_names):
        if ob.contact_dissipation_s_m is not None:
            g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
            laws[g] = (float(ob.contact_stiffness_n_m), float(ob.contact_damping_n_s_m or 0.0),
                       float(ob.contact_dissipation_s_m))
    return SurfaceContactLaw(m.ngeom, laws, timestep_s) if laws else None
