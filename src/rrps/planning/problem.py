"""Stage 4 of planning: the NLP at fixed knot times, its constraints and objective.

Decision vector: the layout's *choice* entries (scaled), plus the epigraph variable s for
the peak objective. Every evaluation solves the crossing conditions for the dependent
entries (elimination, :mod:`rrps.planning.conditions`), samples the motion through the
family's linear basis, and runs the compiled kernel with complex-step derivatives (exact to
rounding) for tau, q, q-dot and q-ddot; the chart-free det J and its gradient come the same
way. Constraint rows, each scaled to O(1) and >= 0 when met:

* ``peak``: s - tau_ij / F0 and s + tau_ij / F0 (epigraph of max |tau|; F0 the static
  lower bound);
* ``stroke``: q_min <= q <= q_max (fraction of the stroke; the shortest and the longest
  leg at each sample);
* ``clearance``: det J keeps the side it must have between the planned physical crossings,
  by ``clearance`` |det J at the knots|, reduced linearly to 0 within ``funnel`` T of each
  planned crossing: another zero of det J, or a tangential touch, breaks it;
* ``bounds``: each moving coordinate in its range (default: what the knots span);
* ``limit q-dot``, ``limit q-ddot``, ``limit tau``: optional per-leg limits.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from rrps import crossing as cr
from rrps._doc import shared
from rrps.planning.conditions import relevant_rows, sensitivity, solve_site
from rrps.planning.families import CHOICE, DEP, Layout, coefficient_basis, sample_basis
from rrps.planning.settings import COMPLEX_STEP, FEASIBLE, PlannerSettings
from rrps.protocol import physical_det, physical_det_gradient
from rrps.rrps3.builtin import as_model

__all__ = ["Limits", "Problem", "kernel_with_gradient"]


@dataclass(frozen=True)
class Limits:
    """Per-leg actuator limits (3,) each, or None: qd (m/s), qdd (m/s^2), tau (N)."""

    qd: tuple | None = None
    qdd: tuple | None = None
    tau: tuple | None = None

    def to_dict(self) -> dict:
        return {"qd_max_m_s": self.qd, "qdd_max_m_s2": self.qdd, "tau_max_N": self.tau}

    @property
    def any(self) -> bool:
        return any(v is not None for v in (self.qd, self.qdd, self.tau))


@shared
def kernel_with_gradient(mech, x, xd, xdd, grad: bool = True):
    """tau, q, q-dot, q-ddot at samples and their Jacobians, by complex steps.

    @@mech_only
    x, xd, xdd : ndarray, shape (N, 3)
    grad : bool
        False: Jacobians of shape (N, 3, 0) and real arithmetic only.

    Returns
    -------
    list of (ndarray, ndarray)
        For tau, q, qd, qdd: the values (N, 3) and their Jacobians (N, 3, 9) with respect
        to (x, x-dot, x-ddot) per sample, through the compiled kernel.
    """
    n, dof = x.shape
    model = as_model(mech)
    if not grad:
        Wa, sig, dlt, q, qd, qdd = cr.evaluate(mech, x, xd, xdd)
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = model.force_factor(x, q) * sig / dlt[:, None]
        return [(f, np.zeros((n, dof, 0))) for f in (tau, q, qd, qdd)]
    base = np.concatenate([x, xd, xdd], axis=1)  # (N, 3 n)
    Z = np.repeat(base[None], 3 * dof + 1, axis=0).astype(complex)
    for d in range(3 * dof):
        Z[d + 1, :, d] += 1j * COMPLEX_STEP
    Z = Z.reshape(-1, 3 * dof)
    zx = Z[:, :dof]
    Wa, sig, dlt, q, qd, qdd = cr.evaluate(mech, zx, Z[:, dof : 2 * dof], Z[:, 2 * dof :])
    tau = model.force_factor(zx, q) * sig / dlt[:, None]
    out = []
    for f in (tau, q, qd, qdd):
        f = f.reshape(3 * dof + 1, n, dof)
        out.append((np.real(f[0]), np.moveaxis(np.imag(f[1:]) / COMPLEX_STEP, 0, -1)))
    return out


class Problem:
    """The NLP at fixed knot times (see the module). ``sites``: the singular knots (their
    dependent/choice split set); ``bounds`` {coordinate: (lo, hi)}; ``sides``: the sign
    det J must have before the first planned physical crossing (it flips at each)."""

    def __init__(
        self,
        mech,
        layout: Layout,
        sites,
        rule,
        varied,
        limits: Limits,
        bounds,
        objective: str,
        settings: PlannerSettings,
        sides: float,
        F0: float,
        Dref: float,
    ):
        self.mech, self.layout, self.sites, self.rule = mech, layout, sites, rule
        self.varied, self.limits, self.bounds, self.objective = varied, limits, bounds, objective
        self.settings, self.F0, self.Dref = settings, F0, Dref
        self.cap, self.J_scale, self.row_margin = np.inf, 1.0, 0.0
        t0, tf = float(layout.times[0]), float(layout.times[-1])
        self.T = tf - t0
        roles = layout.roles()
        self.free = np.nonzero((roles == CHOICE) | (roles == DEP))[0]
        self.choice = np.nonzero(roles == CHOICE)[0]
        pos = {int(f): i for i, f in enumerate(self.free)}
        self._free_of_choice = np.array([pos[int(c)] for c in self.choice], int)
        self._site_maps = [self._site_map(s, pos) for s in sites]
        self.t = self._sample_times(t0, tf)
        self.S0, self.S = sample_basis(layout, self.t, self.free)
        # the pieces' coefficients are linear in the entries: the bounds are imposed on the
        # exact extremes of each piece (roots of x-dot), with gradients by the envelope rule
        self.C0, self.C, self.origins, self.ends = coefficient_basis(layout, self.free)
        self.z0 = layout.vector()[self.choice]
        self.scale = self._scales()
        self._signs, self._margin = self._clearance_pattern(sides)
        self._cache: dict = {}
        self._last: dict = {}
        self._solutions: dict = {}

    #: samples inside every piece of the motion (besides the uniform ones)
    PIECE_SAMPLES = 6

    # ---------------------------------------------------------------- set-up
    def _sample_times(self, t0, tf):
        """settings.samples uniform samples, at least PIECE_SAMPLES in every spline piece
        (short pieces near a crossing move fast), two beside each singular knot, none
        within window * T of one."""
        s = self.settings
        parts = [np.linspace(t0, tf, s.samples)]
        edges = np.sort(np.concatenate([self.layout.times, self.layout.extra_times()]))
        for a, b in zip(edges[:-1], edges[1:]):
            parts.append(np.linspace(a, b, self.PIECE_SAMPLES + 2)[1:-1])
        for site in self.sites:
            parts.append(np.array([site.t - 4 * s.window * self.T, site.t + 4 * s.window * self.T]))
        t = np.unique(np.clip(np.concatenate(parts), t0, tf))
        keep = np.ones(len(t), bool)
        for site in self.sites:
            keep &= np.abs(t - site.t) > s.window * self.T
        return t[keep]

    def _site_map(self, site, pos):
        """Flat indices of a site's dependents and choices, and where they sit in the free
        vector and among the choices."""
        lay = self.layout
        dep = [lay.entry(site.index, r, c) for r, c in site.dependent]
        cho = [lay.entry(site.index, r, c) for r, c in site.choice]
        cidx = {int(c): i for i, c in enumerate(self.choice)}
        rel = relevant_rows(self.rule, site.k)
        cho_rel = [lay.entry(site.index, r, c) for r, c in site.choice if r <= rel]
        return dict(
            dep=np.array(dep, int),
            dep_free=np.array([pos[d] for d in dep], int),
            cho_z=np.array([cidx[c] for c in cho], int),
            cho_rel_z=np.array([cidx[c] for c in cho_rel], int),
        )

    def _scales(self):
        """Step scale of every entry: the knots' span per s^row (rates ~ span / T, ...)."""
        lay = self.layout
        span = np.maximum(np.ptp(lay.jets[:, 0], axis=0), 1e-3)
        per_row = span[None, :] / self.T ** np.arange(lay.order + 1)[:, None]  # (M+1, 3)
        full = np.concatenate(
            [np.broadcast_to(per_row, a.shape).ravel() for a in (lay.jets, lay.extra)]
        )
        return full[self.choice]

    def _clearance_pattern(self, side0):
        """Expected sign of det J at each sample, and the required margin (funnel near
        each planned physical crossing)."""
        s = self.settings
        signs = np.full(len(self.t), float(side0))
        margin = np.full(len(self.t), s.clearance)
        for site in self.sites:
            if site.physical:
                signs[self.t > site.t] *= -1.0
                margin = np.minimum(
                    margin,
                    s.clearance * np.minimum(1.0, np.abs(self.t - site.t) / (s.funnel * self.T)),
                )
        return signs, margin

    # ---------------------------------------------------------------- evaluation
    def entries(self, u, grad: bool = True):
        """(v, dv_free/du, conditions per site): all entries for scaled choices u (with
        ``grad`` False the derivative has no columns)."""
        z = self.z0 + np.asarray(u, float) * self.scale
        v = self.layout.vector().copy()
        v[self.choice] = z
        dvz = np.zeros((len(self.free), len(z) if grad else 0))
        if grad:
            dvz[self._free_of_choice, np.arange(len(z))] = 1.0
        conds: list = []
        for site, mp in zip(self.sites, self._site_maps):
            if not site.physical:
                conds.append(None)
                continue
            jet = self.layout.with_vector(v).jets[site.index, : site.m + 1]
            dep, cs, sens = self._site_solution(site, jet, grad)
            conds.append(cs)
            v[mp["dep"]] = dep
            if grad and len(mp["dep"]):
                dvz[mp["dep_free"][:, None], mp["cho_rel_z"][None, :]] = sens
        return v, (dvz * self.scale[None, :] if grad else dvz), conds

    def _site_solution(self, site, jet, grad: bool):
        """(dependent values, conditions, sensitivity to the relevant choices) at a site,
        cached on the jet rows the conditions depend on (the dependents' previous values
        warm-start the solve)."""
        rel = relevant_rows(self.rule, site.k)
        cache = self._solutions.setdefault(site.index, {})
        key = np.asarray(jet[: rel + 1]).tobytes()
        hit = cache.get(key)
        if hit is None:
            start = jet.copy()
            last = self._last.get(site.index)
            if last is not None:
                for (r, c), val in zip(site.dependent, last):
                    start[r, c] = val
            solved, cs = solve_site(self.mech, site, start, self.rule, self.T, site.dependent)
            dep = np.array([solved[r, c] for r, c in site.dependent], float)
            self._last[site.index] = dep
            hit = [dep, cs, None, solved]
            if len(cache) > 512:
                cache.clear()
            cache[key] = hit
        if grad and hit[2] is None and site.dependent:
            cho = [rc for rc in site.choice if rc[0] <= rel]
            hit[2] = sensitivity(self.mech, site, hit[3], self.rule, self.T, cho)
        return hit[0], hit[1], hit[2]

    def evaluate(self, u, grad: bool = True):
        """Samples, kernel outputs and their gradients with respect to u (cached; with
        ``grad`` False, values only)."""
        key = (np.asarray(u, float).tobytes(), grad)
        if key in self._cache:
            return self._cache[key]
        if not grad and (key[0], True) in self._cache:
            return self._cache[(key[0], True)]
        v, dvu, conds = self.entries(u, grad)
        vf = v[self.free]
        samp = self.S0 + self.S @ vf  # (3, N, 3)
        dsamp = np.einsum("dncf,fu->dncu", self.S, dvu)  # (3, N, 3, nu)
        (tau, Jt), (q, Jq), (qd, Jqd), (qdd, Jqdd) = kernel_with_gradient(
            self.mech, samp[0], samp[1], samp[2], grad
        )
        din = np.concatenate([dsamp[0], dsamp[1], dsamp[2]], axis=1)  # (N, 9, nu)
        if grad:
            D, dD = physical_det_gradient(self.mech, samp[0])
        else:
            N, dof = samp[0].shape
            D, dD = physical_det(self.mech, samp[0]), np.zeros((N, dof))
            Jt = Jq = Jqd = Jqdd = np.zeros((N, dof, 3 * dof))
        ev = dict(
            v=v,
            conds=conds,
            x=samp[0],
            dx=dsamp[0],
            xdd=samp[2],
            dxdd=dsamp[2],
            tau=tau,
            extremes=self._extremes(vf, dvu),
            dtau=np.einsum("noi,niu->nou", Jt, din),
            q=q,
            dq=np.einsum("noi,niu->nou", Jq, din),
            qd=qd,
            dqd=np.einsum("noi,niu->nou", Jqd, din),
            qdd=qdd,
            dqdd=np.einsum("noi,niu->nou", Jqdd, din),
            D=D,
            dD=np.einsum("ni,niu->nu", dD, dsamp[0]),
        )
        self._cache = {key: ev}
        return ev

    def _extremes(self, vf, dvu) -> dict:
        """{coordinate: ((min per piece, its gradient), (max per piece, its gradient))}
        over the exact extremes of each polynomial piece (its ends and the real roots of
        x-dot inside it); the gradient of an extreme is that of x at its time (envelope)."""
        coef = self.C0 + self.C @ vf  # (P, K, 3)
        K = coef.shape[1]
        out = {}
        for c in self.bounds:
            lo_v, lo_g, hi_v, hi_g = [], [], [], []
            for p in range(len(coef)):
                a, b, o = self.ends[p], self.ends[p + 1], self.origins[p]
                ts = [a, b]
                d = (coef[p, 1:, c] * np.arange(1, K))[::-1]
                nz = np.nonzero(np.abs(d) > 1e-300)[0]
                if len(nz) > 1:
                    r = np.roots(d[nz[0] :])
                    r = np.real(r[np.abs(np.imag(r)) <= 1e-9 * (1 + np.abs(r))]) + o
                    ts += [t for t in r if a < t < b]
                tau = np.array(ts) - o
                pw = tau[:, None] ** np.arange(K)[None, :]
                vals = pw @ coef[p, :, c]
                grads = np.einsum("tk,kf,fu->tu", pw, self.C[p, :, c], dvu)
                i, j = int(np.argmin(vals)), int(np.argmax(vals))
                lo_v.append(vals[i])
                lo_g.append(grads[i])
                hi_v.append(vals[j])
                hi_g.append(grads[j])
            out[c] = ((np.array(lo_v), np.array(lo_g)), (np.array(hi_v), np.array(hi_g)))
        return out

    # ---------------------------------------------------------------- NLP rows
    #: weight of the elastic variable e (every row but the epigraph is relaxed to g + e >= 0
    #: with e >= 0 and rho e added to the objective, so that the linearised subproblem is
    #: always consistent even far from feasibility; e = 0 at a feasible solution)
    RHO = 1e3

    @property
    def n(self) -> int:
        """Length of the NLP vector w = [u, (s), e] (s only for the peak objective)."""
        return len(self.choice) + (self.objective == "peak") + 1

    def rows(self, w, elastic: bool = True, grad: bool = True):
        """(g, G, groups): constraint rows g(w) >= 0 (see the module), their Jacobian
        (rows, n) and {group name: slice of rows}; ``elastic``: every row but the
        epigraph relaxed by e = w[-1], and the row e >= 0 added. With ``grad`` False, G is
        None."""
        nu = len(self.choice)
        ev = self.evaluate(np.asarray(w[:nu], float), grad)
        rows: list[np.ndarray] = []  # the blocks of g, and of G (jac_rows)
        jac_rows: list[np.ndarray] = []
        groups: dict[str, slice] = {}

        def add(name, lo_val, lo_grad, hi_val=None, hi_grad=None, scale=1.0):
            """Rows lo_val >= 0 (and hi_val >= 0), divided by scale."""
            vals = [np.ravel(lo_val)] + ([] if hi_val is None else [np.ravel(hi_val)])
            start = sum(len(a) for a in rows)
            rows.append(np.concatenate(vals) / scale)
            if grad:
                grads = [np.reshape(lo_grad, (-1, nu))] + (
                    [] if hi_val is None else [np.reshape(hi_grad, (-1, nu))]
                )
                jac_rows.append(np.concatenate(grads) / scale)
            groups[name] = slice(start, start + len(rows[-1]))

        q_min, q_max = self.mech.stroke
        tau, dtau = ev["tau"], ev["dtau"]
        n = np.arange(len(self.t))
        if self.objective in ("peak", "smooth"):
            s = (w[nu] if self.objective == "peak" else self.cap) * self.F0
            add("peak", s - tau, -dtau, s + tau, dtau, self.F0)
        i_lo, i_hi = np.argmin(ev["q"], axis=1), np.argmax(ev["q"], axis=1)
        add(
            "stroke",
            ev["q"][n, i_lo] - q_min,
            ev["dq"][n, i_lo],
            q_max - ev["q"][n, i_hi],
            -ev["dq"][n, i_hi],
            q_max - q_min,
        )
        sg = self._signs / self.Dref
        add("clearance", sg * ev["D"] - self._margin, sg[:, None] * ev["dD"])
        for c, (lo, hi) in self.bounds.items():
            (mn, dmn), (mx, dmx) = ev["extremes"][c]
            add(
                f"bounds {self.mech.coordinate_names[c]}",
                mn - lo,
                dmn,
                hi - mx,
                -dmx,
                max(hi - lo, 1e-9),
            )
        for name, lim, f in (
            ("limit q-dot", self.limits.qd, "qd"),
            ("limit q-ddot", self.limits.qdd, "qdd"),
            ("limit tau", self.limits.tau, "tau"),
        ):
            if lim is not None:
                lim = np.asarray(lim, float) * (1 - self.settings.limit_margin)
                val, dval = ev[f] / lim, ev["d" + f] / lim[None, :, None]
                add(name, 1 - val, -dval, 1 + val, dval)
        g = np.concatenate(rows) - self.row_margin
        g[~np.isfinite(g)] = -1e6
        if not grad:
            return g, None, groups
        G = np.hstack([np.concatenate(jac_rows), np.zeros((len(g), self.n - nu))])
        G[~np.isfinite(G)] = 0.0
        if self.objective == "peak":
            G[groups["peak"], nu] = 1.0
        if elastic:
            relax = np.ones(len(g), bool)
            if self.objective == "peak":
                relax[groups["peak"]] = False
            g = g + relax * w[-1]
            G[relax, -1] = 1.0
            groups["elastic"] = slice(len(g), len(g) + 1)
            g = np.append(g, w[-1])
            G = np.vstack([G, np.eye(self.n)[-1]])
        return g, G, groups

    def with_cap(self, cap: float, u) -> Problem:
        """The same NLP with the objective 'smooth': the least integral of |x-ddot|^2 with
        |tau| <= cap * F0, scaled to 1 at u (so the elastic weight dominates it); the
        caches are shared."""
        other = copy.copy(self)
        other.objective, other.cap = "smooth", float(cap)
        other.row_margin = 10 * FEASIBLE  # met with room, so SLSQP's last digits stay inside
        J0 = self._smoothness(self.evaluate(np.asarray(u, float)))[0]
        other.J_scale = J0 if np.isfinite(J0) and J0 > 0 else 1.0
        return other

    def _smoothness(self, ev):
        """(integral of |x-ddot|^2 dt / J_scale, its gradient)."""
        wt = np.gradient(self.t)
        J = float(np.sum(wt[:, None] * ev["xdd"] ** 2)) / self.J_scale
        dJ = 2 * np.einsum("n,nc,ncu->u", wt, ev["xdd"], ev["dxdd"]) / self.J_scale
        return J, dJ

    def objective_value(self, w):
        """(f, grad f): the objective (scaled) at w."""
        nu = len(self.choice)
        grad = np.zeros(self.n)
        grad[-1] = self.RHO
        if self.objective == "peak":
            grad[nu] = 1.0
            return float(w[nu] + self.RHO * w[-1]), grad
        ev = self.evaluate(np.asarray(w[:nu], float))
        if self.objective == "smooth":
            J, grad[:nu] = self._smoothness(ev)
            return (J + self.RHO * float(w[-1]), grad) if np.isfinite(J) else (1e12, 0 * grad)
        wt = np.gradient(self.t)  # trapezoid-like weights, s
        E = float(np.sum(wt[:, None] * ev["tau"] ** 2)) / (self.F0**2 * self.T)
        dE = 2 * np.einsum("n,no,nou->u", wt, ev["tau"], ev["dtau"]) / (self.F0**2 * self.T)
        if not np.isfinite(E):
            return 1e12, np.zeros(self.n)
        grad[:nu] = dE
        return E + self.RHO * float(w[-1]), grad

    def peak(self, u) -> float:
        """max |tau| over the NLP's samples, N."""
        t = np.abs(self.evaluate(u, grad=False)["tau"])
        return float(np.max(t)) if np.all(np.isfinite(t)) else np.inf

    def violation(self, u) -> tuple[float, str]:
        """(largest scaled violation of any row but the epigraph, its group) at u."""
        w = np.concatenate([u, np.zeros(self.n - len(u))])
        g, _, groups = self.rows(w, elastic=False, grad=False)
        worst, name = 0.0, ""
        for k, sl in groups.items():
            if k == "peak" or sl.stop == sl.start:
                continue
            v = float(np.max(-g[sl]))
            if v > worst:
                worst, name = v, k
        return worst, name
