"""Compiled kernels for time marching (numba): the model's residual for one real state, and the
sparse triangular solves of an LU factorization.

:meth:`AeroelasticModel.residual` is the reference: vectorised over batches and complex-safe,
which the complex-step Jacobian needs.  For a single real evaluation it spends most of its time in
NumPy's per-call overhead (some 30 small cross products and stacks over 31 nodes, ~0.8 ms); a
Newton iteration of the time marching evaluates it once.  This module evaluates the same
equations (paper eqs. 5-6, 9-16, 20-37 and the nodal jump conditions, in the same order of
operations where it matters) in one compiled loop over elements and nodes, in tens of
microseconds.  It is equal to the reference to round-off (tests/test_marching.py).

Requires numba; :func:`available` says whether it is installed.  Compiled with NumPy's error model
(a division by zero gives inf or NaN, as in the reference, rather than raising), so a state outside
the model's range shows up as a non-finite residual either way.  Each of its arrays is the
model's own (geometry, section, pods, inflow), gathered once by :class:`CompiledResidual`.
"""

from __future__ import annotations

import numpy as np

from .layout import NODE_FIELDS
from .system import AeroelasticModel

try:  # pragma: no cover - exercised through available()
    import numba
except ImportError:  # pragma: no cover
    numba = None

#: the equation blocks whose first row the kernel needs, in this order
_EQ_BLOCKS = ("elem_F", "elem_M", "elem_V", "elem_Omega", "elem_g", "node_F", "node_M", "tip_left_F",
              "tip_left_M", "tip_right_F", "tip_right_M", "gravity_ref", "inflow")
_IN_BLOCKS = ("flap", "thrust", "strip_load")


def available():
    """True if numba is installed (the compiled residual can be used)."""
    return numba is not None


def _residual(st_off, eq_off, in_off, C, R, S, T, mu, xi, inertia, y_mc, y_ac, aero, dl, g0, ref,
              surface_of_element, motor_of_node, node_mass, node_offset, pod_area, pod_cla, pod_cd0, pod_normal,
              inflow_A, inflow_b, inflow_c, xdot, x, u, r, gbar_out):
    """The residual of :meth:`AeroelasticModel.residual` for one real (x_dot, x, u) into ``r``;
    the element averages g_bar (element frames) into ``gbar_out`` (n_elements, 3)."""
    nn = C.shape[0]
    ne = nn - 1
    ni = inflow_b.shape[0]
    oFl, oFr, oMl, oMr, oV, oW, og, olam = st_off[0], st_off[1], st_off[2], st_off[3], st_off[4], st_off[5], \
        st_off[6], st_off[7]
    b, rho, cl0, cl_beta, cm0, cm_beta, cla, cd, cm_alpha = aero[0], aero[1], aero[2], aero[3], aero[4], aero[5], \
        aero[6], aero[7], aero[8]
    half_b = 0.5 * b
    va = np.empty(3)
    vb = np.empty(3)
    wa = np.empty(3)
    wb = np.empty(3)
    ga = np.empty(3)
    gb = np.empty(3)
    vda = np.empty(3)
    vdb = np.empty(3)
    wda = np.empty(3)
    wdb = np.empty(3)
    Fb = np.empty(3)
    Mb = np.empty(3)
    Fdb = np.empty(3)
    Mdb = np.empty(3)
    Vbar = np.empty(3)
    Wbar = np.empty(3)
    gbar = np.empty(3)
    Vdbar = np.empty(3)
    Wdbar = np.empty(3)
    gam = np.empty(3)
    kap = np.empty(3)
    gamd = np.empty(3)
    kapd = np.empty(3)
    P = np.empty(3)
    H = np.empty(3)
    Pd = np.empty(3)
    Hd = np.empty(3)
    tmp = np.empty(3)
    tmp2 = np.empty(3)
    f = np.empty(3)
    m = np.empty(3)
    for e in range(ne):
        n1 = e + 1
        for i in range(3):
            # right end of element e: node e+1's values rotated into element e's frame (C^T X)
            sv = 0.0
            sw = 0.0
            sg = 0.0
            svd = 0.0
            swd = 0.0
            for j in range(3):
                c = C[n1, j, i]
                sv += c * x[oV + 3 * n1 + j]
                sw += c * x[oW + 3 * n1 + j]
                sg += c * x[og + 3 * n1 + j]
                svd += c * xdot[oV + 3 * n1 + j]
                swd += c * xdot[oW + 3 * n1 + j]
            vb[i] = sv
            wb[i] = sw
            gb[i] = sg
            vdb[i] = svd
            wdb[i] = swd
            va[i] = x[oV + 3 * e + i]
            wa[i] = x[oW + 3 * e + i]
            ga[i] = x[og + 3 * e + i]
            vda[i] = xdot[oV + 3 * e + i]
            wda[i] = xdot[oW + 3 * e + i]
            Fb[i] = 0.5 * (x[oFr + 3 * e + i] + x[oFl + 3 * n1 + i])
            Mb[i] = 0.5 * (x[oMr + 3 * e + i] + x[oMl + 3 * n1 + i])
            Fdb[i] = 0.5 * (xdot[oFr + 3 * e + i] + xdot[oFl + 3 * n1 + i])
            Mdb[i] = 0.5 * (xdot[oMr + 3 * e + i] + xdot[oMl + 3 * n1 + i])
            Vbar[i] = 0.5 * (va[i] + vb[i])
            Wbar[i] = 0.5 * (wa[i] + wb[i])
            gbar[i] = 0.5 * (ga[i] + gb[i])
            Vdbar[i] = 0.5 * (vda[i] + vdb[i])
            Wdbar[i] = 0.5 * (wda[i] + wdb[i])
            gbar_out[e, i] = gbar[i]
        for i in range(3):  # eqs. (5)-(6)
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            s4 = 0.0
            s5 = 0.0
            for j in range(3):
                s1 += R[i, j] * Fb[j] + S[i, j] * Mb[j]
                s2 += S[j, i] * Fb[j] + T[i, j] * Mb[j]
                s3 += R[i, j] * Fdb[j] + S[i, j] * Mdb[j]
                s4 += S[j, i] * Fdb[j] + T[i, j] * Mdb[j]
                s5 += inertia[i, j] * Wbar[j]
            gam[i] = s1
            kap[i] = s2
            gamd[i] = s3
            kapd[i] = s4
            H[i] = s5
        _cross(Wbar, xi, tmp)
        for i in range(3):
            P[i] = mu * (Vbar[i] + tmp[i])
        _cross(xi, Vbar, tmp)
        for i in range(3):
            H[i] += mu * tmp[i]
        _cross(Wdbar, xi, tmp)
        for i in range(3):
            Pd[i] = mu * (Vdbar[i] + tmp[i])
        _cross(xi, Vdbar, tmp)
        for i in range(3):
            s = 0.0
            for j in range(3):
                s += inertia[i, j] * Wdbar[j]
            Hd[i] = mu * tmp[i] + s
        # ---- airloads, eqs. (22)-(37)
        Va2 = Vbar[1] + (Wbar[2] * y_mc[0] - Wbar[0] * y_mc[2])
        Va3 = Vbar[2] + (Wbar[0] * y_mc[1] - Wbar[1] * y_mc[0])
        Wa1 = Wbar[0]
        Vad3 = Vdbar[2] + (Wdbar[0] * y_mc[1] - Wdbar[1] * y_mc[0])
        Wad1 = Wdbar[0]
        VT = np.sqrt(Va2 * Va2 + Va3 * Va3)
        j = surface_of_element[e]
        beta = u[in_off[0] + j] if j >= 0 else 0.0
        strip = u[in_off[2] + e]
        lam0 = 0.0
        for k in range(ni):
            lam0 += inflow_b[k] * x[olam + ni * e + k]
        lam0 *= 0.5
        cl = cl0 + cl_beta * beta
        cm = cm0 + cm_beta * beta
        f2 = rho * b * (-cl * VT * Va3 + cla * (Va3 + lam0) ** 2 - cd * VT * Va2)
        f3 = rho * b * (cl * VT * Va2 - cla * half_b * Vad3 - cla * Va2 * (Va3 + lam0 - half_b * Wa1)
                        - cd * VT * Va3)
        f2 = f2 - strip * Va3 / VT
        f3 = f3 + strip * Va2 / VT
        m1 = 2 * rho * b ** 2 * (cm * VT ** 2 - cm_alpha * VT * Va3 - (b / 8) * cla * Va2 * Wa1
                                  - (b ** 2 / 32) * cla * Wad1 + (b / 8) * cla * Vad3)
        f[0] = 0.0
        f[1] = f2
        f[2] = f3
        _cross(y_ac, f, m)
        m[0] += m1
        rin = eq_off[12] + ni * e
        down = Vad3 - half_b * Wad1
        for k in range(ni):
            s = 0.0
            for jj in range(ni):
                s += inflow_A[k, jj] * xdot[olam + ni * e + jj]
            r[rin + k] = s + (VT / b) * x[olam + ni * e + k] + down * inflow_c[k]
        # external loads with gravity
        mg = mu * g0
        for i in range(3):
            f[i] = f[i] + mg * gbar[i]
            tmp2[i] = mg * gbar[i]
        _cross(xi, tmp2, tmp)
        for i in range(3):
            m[i] = m[i] + tmp[i]
        # ---- element rows, eqs. (9)-(12) and (20)
        rF = eq_off[0] + 3 * e
        rM = eq_off[1] + 3 * e
        rV = eq_off[2] + 3 * e
        rW = eq_off[3] + 3 * e
        rg = eq_off[4] + 3 * e
        for i in range(3):
            dF = (x[oFl + 3 * n1 + i] - x[oFr + 3 * e + i]) / dl
            dM = (x[oMl + 3 * n1 + i] - x[oMr + 3 * e + i]) / dl
            r[rF + i] = Pd[i] + _cross_i(Wbar, P, i) - (dF + _cross_i(kap, Fb, i) + f[i])
            e1g_x_F = _cross_e1g(gam, Fb, i)
            r[rM + i] = Hd[i] + _cross_i(Wbar, H, i) + _cross_i(Vbar, P, i) - (dM + _cross_i(kap, Mb, i) + e1g_x_F + m[i])
            r[rV + i] = gamd[i] - ((vb[i] - va[i]) / dl + _cross_i(kap, Vbar, i) + _cross_e1g(gam, Wbar, i))
            r[rW + i] = kapd[i] - ((wb[i] - wa[i]) / dl + _cross_i(kap, Wbar, i))
            r[rg + i] = -((gb[i] - ga[i]) / dl + _cross_i(kap, gbar, i))
    # ---- nodes: jump conditions with point masses, pod aerodynamics and thrust
    Vn = np.empty(3)
    Wn = np.empty(3)
    Vdn = np.empty(3)
    Wdn = np.empty(3)
    Vp = np.empty(3)
    Pp = np.empty(3)
    Hp = np.empty(3)
    Ppd = np.empty(3)
    Hpd = np.empty(3)
    fc = np.empty(3)
    mc = np.empty(3)
    for n in range(nn):
        mn = node_mass[n]
        xin = node_offset[n]
        for i in range(3):
            Vn[i] = x[oV + 3 * n + i]
            Wn[i] = x[oW + 3 * n + i]
            Vdn[i] = xdot[oV + 3 * n + i]
            Wdn[i] = xdot[oW + 3 * n + i]
        _cross(Wn, xin, tmp)
        for i in range(3):
            Vp[i] = Vn[i] + tmp[i]
            Pp[i] = mn * Vp[i]
        _cross(xin, Pp, Hp)
        _cross(Wdn, xin, tmp)
        for i in range(3):
            Ppd[i] = mn * (Vdn[i] + tmp[i])
        _cross(xin, Ppd, Hpd)
        nrm = pod_normal[n]
        uc = Vp[1]
        w = Vp[0] * nrm[0] + Vp[1] * nrm[1] + Vp[2] * nrm[2]
        VTp = np.sqrt(uc * uc + w * w)
        qs = 0.5 * rho * pod_area[n]
        f_chord = qs * (pod_cla[n] * w ** 2 - pod_cd0[n] * VTp * uc)
        f_norm = qs * (-pod_cla[n] * uc * w - pod_cd0[n] * VTp * w)
        j = motor_of_node[n]
        thrust = u[in_off[1] + j] if j >= 0 else 0.0
        for i in range(3):
            fpod = f_norm * nrm[i] + (f_chord if i == 1 else 0.0)
            tmp2[i] = (mn * g0) * x[og + 3 * n + i] + fpod
            fc[i] = tmp2[i] + (thrust if i == 1 else 0.0)
        _cross(xin, tmp2, mc)
        rF = eq_off[5] + 3 * n
        rM = eq_off[6] + 3 * n
        for i in range(3):
            sF = 0.0
            sM = 0.0
            for jj in range(3):
                sF += C[n, i, jj] * x[oFl + 3 * n + jj]
                sM += C[n, i, jj] * x[oMl + 3 * n + jj]
            r[rF + i] = Ppd[i] + _cross_i(Wn, Pp, i) - (x[oFr + 3 * n + i] - sF + fc[i])
            r[rM + i] = Hpd[i] + _cross_i(Wn, Hp, i) + _cross_i(Vn, Pp, i) - (x[oMr + 3 * n + i] - sM + mc[i])
    for i in range(3):
        r[eq_off[7] + i] = x[oFl + i]
        r[eq_off[8] + i] = x[oMl + i]
        r[eq_off[9] + i] = x[oFr + 3 * (nn - 1) + i]
        r[eq_off[10] + i] = x[oMr + 3 * (nn - 1) + i]
    # ---- gravity at the reference node, eq. (21)
    for i in range(3):
        Wn[i] = x[oW + 3 * ref + i]
        Vn[i] = x[og + 3 * ref + i]
    _cross(Wn, Vn, tmp)
    r[eq_off[11]] = xdot[og + 3 * ref] + tmp[0]
    r[eq_off[11] + 1] = xdot[og + 3 * ref + 1] + tmp[1]
    r[eq_off[11] + 2] = np.sqrt(Vn[0] ** 2 + Vn[1] ** 2 + Vn[2] ** 2) - 1.0


def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


def _cross_i(a, b, i):
    if i == 0:
        return a[1] * b[2] - a[2] * b[1]
    if i == 1:
        return a[2] * b[0] - a[0] * b[2]
    return a[0] * b[1] - a[1] * b[0]


def _cross_e1g(gam, b, i):
    """Component i of (e1 + gamma) x b."""
    a0 = 1.0 + gam[0]
    if i == 0:
        return gam[1] * b[2] - gam[2] * b[1]
    if i == 1:
        return gam[2] * b[0] - a0 * b[2]
    return a0 * b[1] - gam[1] * b[0]


def _lu_solve(Lp, Li, Lx, Up, Ui, Ux, Ud, perm_r, perm_c, b, work, out):
    """x = A^-1 b from SuperLU's factors Pr A Pc = L U (CSC; L unit lower, Ud the diagonal's
    positions in U), into ``out``."""
    n = b.shape[0]
    for i in range(n):
        work[perm_r[i]] = b[i]
    for j in range(n):
        xj = work[j]
        if xj != 0.0:
            for p in range(Lp[j], Lp[j + 1]):
                i = Li[p]
                if i > j:
                    work[i] -= Lx[p] * xj
    for j in range(n - 1, -1, -1):
        xj = work[j] / Ux[Ud[j]]
        work[j] = xj
        if xj != 0.0:
            for p in range(Up[j], Up[j + 1]):
                i = Ui[p]
                if i < j:
                    work[i] -= Ux[p] * xj
    for i in range(n):
        out[i] = work[perm_c[i]]


def strip_filter_rows(z, zdot, a, gust, gbar, rows):
    """Rows z_dot + a z - w (-g_bar_3/|g_bar|) of per-strip diagonal first-order gust filters into
    ``rows`` (z strip-major, ``a`` per term, g_bar per strip in the element frame)."""
    ne = gust.shape[0]
    nt = a.shape[0]
    for e in range(ne):
        g0, g1, g2 = gbar[e, 0], gbar[e, 1], gbar[e, 2]
        wash = gust[e] * (-g2 / np.sqrt(g0 * g0 + g1 * g1 + g2 * g2))
        for i in range(nt):
            k = e * nt + i
            rows[k] = zdot[k] + a[i] * z[k] - wash


def strip_loads(z, lift_per_state, strip_load):
    """sum_i lift_per_state_i z_{n,i} of every strip n into ``strip_load``."""
    ne = strip_load.shape[0]
    nt = lift_per_state.shape[0]
    for e in range(ne):
        s = 0.0
        for i in range(nt):
            s += lift_per_state[i] * z[e * nt + i]
        strip_load[e] = s


def chain_frames(R, p, Cl, start_node, start_frame, C_node, r):
    """Node frames ``C_node`` (n_nodes, 3, 3) and positions ``r`` (n_nodes, 3) of one state, chained
    element by element from ``start_node`` (frame ``start_frame``, position 0) with each element's
    rotation ``R`` (n_elements, 3, 3) and offset ``p`` (n_elements, 3) (:func:`.shape.element_steps`)
    and the nodes' left-to-node rotations ``Cl``: the two loops of :func:`.shape._integrate` for one
    state, which in NumPy cost some 200 small-array calls (0.4-0.7 ms a step of the nonlinear plant)."""
    ne = R.shape[0]
    t = np.empty((3, 3))
    for i in range(3):
        r[start_node, i] = 0.0
        for j in range(3):
            C_node[start_node, i, j] = start_frame[i, j]
    for e in range(start_node, ne):  # outwards to the right: element e starts at node e
        for i in range(3):
            s = 0.0
            for k in range(3):
                s += C_node[e, i, k] * p[e, k]
            r[e + 1, i] = r[e, i] + s
            for j in range(3):  # t = C_e R_e
                s = 0.0
                for k in range(3):
                    s += C_node[e, i, k] * R[e, k, j]
                t[i, j] = s
        for i in range(3):  # C_e+1 = t Cl_e+1^T
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += t[i, k] * Cl[e + 1, j, k]
                C_node[e + 1, i, j] = s
    for e in range(start_node - 1, -1, -1):  # outwards to the left: element e ends at node e + 1
        for i in range(3):  # t = C_e+1 Cl_e+1
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += C_node[e + 1, i, k] * Cl[e + 1, k, j]
                t[i, j] = s
        for i in range(3):  # C_e = t R_e^T (R^-1 = R^T)
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += t[i, k] * R[e, j, k]
                C_node[e, i, j] = s
        for i in range(3):
            s = 0.0
            for k in range(3):
                s += C_node[e, i, k] * p[e, k]
            r[e, i] = r[e + 1, i] - s


if numba is not None:
    chain_frames = numba.njit(cache=True, boundscheck=False, error_model="numpy")(chain_frames)
    strip_filter_rows = numba.njit(cache=True, boundscheck=False, error_model="numpy")(strip_filter_rows)
    strip_loads = numba.njit(cache=True, boundscheck=False, error_model="numpy")(strip_loads)
    _lu_solve = numba.njit(cache=True, boundscheck=False, error_model="numpy")(_lu_solve)
    _cross = numba.njit(cache=True, inline="always", error_model="numpy")(_cross)
    _cross_i = numba.njit(cache=True, inline="always", error_model="numpy")(_cross_i)
    _cross_e1g = numba.njit(cache=True, inline="always", error_model="numpy")(_cross_e1g)
    _residual = numba.njit(cache=True, boundscheck=False, error_model="numpy")(_residual)


class CompiledResidual:
    """The model's residual for one real state, compiled (see module docstring).

    Parameters
    ----------
    model : AeroelasticModel

    Raises
    ------
    ImportError
        numba is not installed.
    """

    def __init__(self, model: AeroelasticModel):
        if numba is None:
            raise ImportError("the compiled residual needs numba (pip install numba)")
        self.model = model
        st, eq, inp = model.states, model.equations, model.inputs
        geo, sec, a = model.geometry, model.section, model.aircraft.aero
        motor_of_node = np.full(geo.n_nodes, -1)
        for j, n in enumerate(model.motor_nodes):
            if motor_of_node[n] >= 0:
                raise ValueError(f"two motors at node {n + 1}: the compiled residual takes one per node")
            motor_of_node[n] = j
        if np.any(model.flap_incidence.sum(axis=1) > 1):
            raise ValueError("an element under two control surfaces")
        aero = np.array([model.b, model.rho, a.lift_coefficient_zero, a.lift_per_flap_per_rad, a.moment_coefficient,
                         a.moment_per_flap_per_rad, a.lift_slope_per_rad, a.drag_coefficient,
                         a.moment_per_alpha_per_rad])
        f64 = lambda v: np.ascontiguousarray(v, dtype=float)  # noqa: E731
        self._args = (
            np.array([st.slices[f].start for f in NODE_FIELDS + ("lambda",)], dtype=np.int64),
            np.array([eq.slices[b].start for b in _EQ_BLOCKS], dtype=np.int64),
            np.array([inp.slices[b].start for b in _IN_BLOCKS], dtype=np.int64),
            f64(geo.left_to_node), f64(sec.R), f64(sec.S), f64(sec.T), float(sec.mu), f64(sec.xi),
            f64(sec.inertia), f64(model.y_mc), f64(model.y_ac), aero, float(geo.element_length_m),
            float(model.g0), int(geo.reference_node), np.ascontiguousarray(model.surface_of_element, dtype=np.int64),
            motor_of_node.astype(np.int64), f64(model.node_mass), f64(model.node_offset), f64(model.pod_area),
            f64(model.pod_cla), f64(model.pod_cd0), f64(model.pod_normal), f64(model.inflow.A), f64(model.inflow.b),
            f64(model.inflow.c))
        self.n_equations = eq.size
        self.n_elements = geo.n_elements

    def residual(self, xdot, x, u, out=None, gbar_out=None):
        """R(x_dot, x, u) (1-D real arrays) into ``out``; g_bar of every element into ``gbar_out``.

        Returns ``out`` (allocated if None).
        """
        if out is None:
            out = np.empty(self.n_equations)
        if gbar_out is None:
            gbar_out = np.empty((self.n_elements, 3))
        _residual(*self._args, xdot, x, u, out, gbar_out)
        return out


class SparseLU:
    """SuperLU factorization of a sparse matrix with a compiled triangular solve.

    ``scipy.sparse.linalg.splu(...).solve`` spends most of a solve of this size (1,011 unknowns,
    29k non-zeros in L + U) in per-call overhead; the same substitutions in one compiled loop over
    the factors' columns are several times faster and give the same result to round-off.  Without
    numba, :meth:`solve` is SuperLU's own.

    A copy (pickle) factors the same matrix again: SuperLU's factors do not pickle, and a plant
    built in another process (the ROS node's retrim) is sent back pickled.  The factorization is
    deterministic, so the copy solves bit for bit as the original.

    Parameters
    ----------
    matrix : scipy.sparse matrix, square
    """

    def __init__(self, matrix):
        import scipy.sparse.linalg as spla

        self._matrix = matrix.tocsc()
        self.lu = spla.splu(self._matrix)
        n = matrix.shape[0]
        self._work = np.empty(n)
        self._args = None
        if numba is not None:
            L, U = self.lu.L.tocsc(), self.lu.U.tocsc()
            L.sort_indices()
            U.sort_indices()
            diag = np.empty(n, dtype=np.int64)
            for j in range(n):
                col = U.indices[U.indptr[j]:U.indptr[j + 1]]
                hit = np.flatnonzero(col == j)
                if hit.size != 1:
                    raise np.linalg.LinAlgError(f"U has no diagonal entry in column {j}")
                diag[j] = U.indptr[j] + hit[0]
            self._args = (L.indptr.astype(np.int64), L.indices.astype(np.int64), L.data, U.indptr.astype(np.int64),
                          U.indices.astype(np.int64), U.data, diag, self.lu.perm_r.astype(np.int64),
                          self.lu.perm_c.astype(np.int64))

    def __reduce__(self):
        return (SparseLU, (self._matrix,))

    def solve(self, b, out=None):
        """A^-1 b for a 1-D real ``b`` (into ``out`` if given)."""
        if self._args is None:
            x = self.lu.solve(b)
            if out is not None:
                out[:] = x
                return out
            return x
        if out is None:
            out = np.empty_like(b)
        _lu_solve(*self._args, b, self._work, out)
        return out
