"""An event-based 2D pool simulator after pooltool (Leckie & Greenspan's analytic motion between predicted events).

Each ball is stationary, spinning, sliding, rolling or pocketed; within a state its motion is a closed-form polynomial
in time, so the simulator jumps from one predicted event to the next (state transition, ball-ball, ball-cushion,
ball-pocket) instead of stepping time. The equations and their sources are in `docs/physics.md`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources

import numpy as np

from icprl_envs_pool import kernels

STATIONARY, SPINNING, SLIDING, ROLLING, POCKETED = 0, 1, 2, 3, 4
MAX_EVENTS = 3000  # a shot that has not settled by then is stopped where it is (balls left touching can chatter)
_EPS_T = 1e-9  # s: events closer than this to "now" are the event just resolved
_EPS_V = 1e-9  # m/s: slower than this counts as at rest
_RAIL_KINDS = ("linear", "circular", "pocket")  # kernels.LINEAR, CIRCULAR, POCKET
_compiled = kernels.AVAILABLE  # numba's kernels where they reproduce the numpy path (kernels.py), else numpy


def use_compiled(on: bool = True) -> bool:
    """Run event prediction and motion compiled (numba, `kernels.py`) or in numpy; both give the same floats bit
    for bit. Returns the previous setting; ValueError (with the reason) where the compiled path is not available."""
    global _compiled
    if on and not kernels.AVAILABLE:
        raise ValueError(f"the compiled solver is not available: {kernels.REASON}")
    previous, _compiled = _compiled, on
    return previous


def compiled() -> bool:
    """Whether the solver runs its compiled kernels now."""
    return _compiled


@dataclass(frozen=True)
class BallParams:
    """pooltool's default ball: mass, radius, cloth friction (slide, roll, spin), restitutions, cushion friction."""

    m: float
    R: float
    u_s: float
    u_r: float
    u_sp: float
    u_b: float
    e_b: float
    e_c: float
    f_c: float
    g: float


@dataclass(frozen=True)
class Table:
    """The pocket table: playing area, pockets (capture circles), cushion segments and circular jaw tips."""

    w: float
    l: float
    pocket_ids: tuple[str, ...]
    pocket_xy: np.ndarray
    pocket_r: np.ndarray
    linear_ids: tuple[str, ...]
    linear_names: tuple[str, ...]
    linear_p1: np.ndarray
    linear_p2: np.ndarray
    circular_ids: tuple[str, ...]
    circular_names: tuple[str, ...]
    circular_xy: np.ndarray
    circular_r: np.ndarray


@dataclass(frozen=True)
class Physics:
    """Everything constant about the world: table, ball, cue and the collision-model parameters."""

    table: Table
    ball: BallParams
    cue_mass: float
    cue_end_mass: float
    friction_abc: tuple[float, float, float]
    omega_ratio: float
    cushion_height: float
    respot_xy: tuple[float, float]
    constants: dict


@lru_cache(maxsize=1)
def default_physics() -> Physics:
    """pooltool 0.6.0's defaults, read from the package's copy of its constants."""
    raw = json.loads(resources.files("icprl_envs_pool").joinpath("data/pooltool_constants.json").read_text())
    bp = raw["ball"]
    ball = BallParams(
        m=bp["m"], R=bp["R"], u_s=bp["u_s"], u_r=bp["u_r"], u_sp=bp["u_sp_proportionality"] * bp["R"],
        u_b=bp["u_b"], e_b=bp["e_b"], e_c=bp["e_c"], f_c=bp["f_c"], g=bp["g"],
    )
    pk, lc, cc = raw["pockets"], raw["linear_cushions"], raw["circular_cushions"]
    table = Table(
        w=raw["w"], l=raw["l"],
        pocket_ids=tuple(pk), pocket_xy=np.array([p["center"] for p in pk.values()]),
        pocket_r=np.array([p["radius"] for p in pk.values()]),
        linear_ids=tuple(lc), linear_names=tuple(c["name"] for c in lc.values()),
        linear_p1=np.array([c["p1"] for c in lc.values()]), linear_p2=np.array([c["p2"] for c in lc.values()]),
        circular_ids=tuple(cc), circular_names=tuple(c["name"] for c in cc.values()),
        circular_xy=np.array([c["center"] for c in cc.values()]),
        circular_r=np.array([c["radius"] for c in cc.values()]),
    )
    fr = raw["ball_ball_friction"]
    return Physics(
        table=table, ball=ball, cue_mass=raw["cue"]["M"], cue_end_mass=raw["cue"]["end_mass"],
        friction_abc=(fr["a"], fr["b"], fr["c"]), omega_ratio=raw["cushion_omega_ratio"],
        cushion_height=raw["cushion_height"],
        respot_xy=tuple(raw["respot_cue_xy"]), constants=raw,
    )


# ---- the cue strike ---------------------------------------------------------------------------------------------
def cue_strike(phys: Physics, V0: float, phi_deg: float, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """(v_xy, w_xyz) of the cue ball right after an instantaneous point strike at offsets (a, b) (fractions of R,
    pooltool's signs: a > 0 the left of the ball, b > 0 its top), cue level (theta = 0). Squirt turns v off phi."""
    m, R, M = phys.ball.m, phys.ball.R, phys.cue_mass
    speed = 2.0 * V0 / (1.0 + m / M + 2.5 * (a * a + b * b))
    squirt = -math.atan(2.5 * a * math.sqrt(1 - a * a) / (1.0 + m / phys.cue_end_mass + 2.5 * (1 - a * a)))
    phi = math.radians(phi_deg)
    heading = phi + squirt
    v = np.array([speed * math.cos(heading), speed * math.sin(heading)])
    spin = 2.5 * speed / R
    w = np.array([-spin * b * math.sin(phi), spin * b * math.cos(phi), -spin * a])
    return v, w


# ---- collision models -------------------------------------------------------------------------------------------
def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def resolve_ball_ball(phys: Physics, v1, w1, v2, w2, n):
    """pooltool's frictional inelastic ball-ball collision (Alciatore TP A-5, A-6, A-14): restitution along the
    line of centres n, friction impulse on the contact slip limited to no-slip. Returns (v1, w1, v2, w2)."""
    R, e = phys.ball.R, phys.ball.e_b
    c, s = n[0], n[1]

    def rot(vec):  # into the frame whose x axis is n
        return (c * vec[0] + s * vec[1], -s * vec[0] + c * vec[1], vec[2] if len(vec) > 2 else 0.0)

    def unrot(vec):
        return (c * vec[0] - s * vec[1], s * vec[0] + c * vec[1], vec[2])

    a1, b1, a2, b2 = rot(v1), rot(w1), rot(v2), rot(w2)
    v1n = 0.5 * ((1 - e) * a1[0] + (1 + e) * a2[0])
    v2n = 0.5 * ((1 + e) * a1[0] + (1 - e) * a2[0])
    dvn = abs(v2n - v1n)
    tv1, tv2 = (0.0, a1[1], a1[2]), (0.0, a2[1], a2[2])
    tw1, tw2 = (0.0, b1[1], b1[2]), (0.0, b2[1], b2[2])

    def slip(va, wa, vb, wb):  # contact-point velocity of ball 1 relative to ball 2 (contact at +R x on ball 1)
        return (0.0, (va[1] + R * wa[2]) - (vb[1] - R * wb[2]), (va[2] - R * wa[1]) - (vb[2] + R * wb[1]))

    s12 = slip(tv1, tw1, tv2, tw2)
    speed = math.hypot(s12[1], s12[2])
    fa, fb, fc = phys.friction_abc
    u_b = fa + fb * math.exp(-fc * speed)
    sticks = True
    if speed > 1e-12:
        dv = (0.0, -u_b * dvn * s12[1] / speed, -u_b * dvn * s12[2] / speed)
        dw = tuple(2.5 / R * x for x in _cross((1.0, 0.0, 0.0), dv))
        nv1 = tuple(p + q for p, q in zip(tv1, dv))
        nw1 = tuple(p + q for p, q in zip(tw1, dw))
        nv2 = tuple(p - q for p, q in zip(tv2, dv))
        nw2 = tuple(p + q for p, q in zip(tw2, dw))
        after = slip(nv1, nw1, nv2, nw2)
        sticks = s12[1] * after[1] + s12[2] * after[2] <= 0
    if sticks:  # friction enough to stop the slip: the no-slip impulse instead
        dvel = tuple(p - q for p, q in zip(tv1, tv2))
        wsum = tuple(p + q for p, q in zip(tw1, tw2))
        cw = _cross(wsum, (1.0, 0.0, 0.0))
        dv = tuple(-(dvel[i] + R * cw[i]) / 7.0 for i in range(3))
        cx = _cross((1.0, 0.0, 0.0), dvel)
        dw = tuple(-(5.0 / 14.0) * (cx[i] / R + wsum[i]) for i in range(3))
        nv1 = tuple(p + q for p, q in zip(tv1, dv))
        nw1 = tuple(p + q for p, q in zip(tw1, dw))
        nv2 = tuple(p - q for p, q in zip(tv2, dv))
        nw2 = tuple(p + q for p, q in zip(tw2, dw))
    nv1 = (v1n, nv1[1], nv1[2])
    nv2 = (v2n, nv2[1], nv2[2])
    nw1 = (b1[0], nw1[1], nw1[2])
    nw2 = (b2[0], nw2[1], nw2[2])
    o1, o2 = unrot(nv1), unrot(nv2)
    return np.array(o1[:2]), np.array(unrot(nw1)), np.array(o2[:2]), np.array(unrot(nw2))


def _first_upcrossing(f, lo: float, hi: float, samples: int = 48) -> float:
    """The first t in [lo, hi] where f turns from <= 0 to > 0 (scan, then bisection); hi if it never does."""
    step = (hi - lo) / samples
    a, fa = lo, f(lo)
    for k in range(1, samples + 1):
        b = lo + k * step
        fb = f(b)
        if fa <= 0 < fb:
            for _ in range(50):
                mid = 0.5 * (a + b)
                if f(mid) <= 0:
                    a = mid
                else:
                    b = mid
            return 0.5 * (a + b)
        a, fa = b, fb
    return hi


def stronge_compliant(v_t0: float, v_n0: float, mu: float, e_n: float, omega_ratio: float) -> tuple[float, float]:
    """Final (tangential, normal) contact velocities of a sphere striking a compliant half-space with friction
    (Stronge, Impact Mechanics, 2nd ed., ch. 5; pooltool's `stronge_compliant`). v_n0 < 0, v_t0 <= 0.
    Time is scaled so that the normal frequency is 1: compression ends at pi/2."""
    beta = 3.5  # beta_t / beta_n for a sphere on a half-space
    eta2 = beta / omega_ratio**2
    w_t = omega_ratio
    t_c = math.pi / 2
    t_f = (1 + e_n) * t_c
    shift = t_c * (1 - 1 / e_n)
    r = v_t0 / v_n0

    def phase(t):
        return t / e_n + shift

    if r > mu * ((1 + e_n) * beta - eta2 / e_n):  # gross slip throughout
        v_tf = v_t0 - mu * v_n0 * beta * (1 + e_n)
    elif r < mu * eta2:  # sticks at first, slips during restitution
        if abs(r) < 1e-12:
            t_slip = t_f
        else:
            t_slip = _first_upcrossing(
                lambda t: abs(r * math.sin(w_t * t)) - mu * eta2 * w_t * math.sin(phase(t)), t_c, t_f)
        v_tf = v_t0 * math.cos(w_t * t_slip) + mu * v_n0 * beta * e_n * (1 + math.cos(phase(t_slip)))
    else:  # slips, sticks, slips again
        if r <= mu * beta:
            x = (r / mu - beta) / (eta2 - beta)
            t_stick = t_c * (2 / math.pi) * math.acos(max(-1.0, min(1.0, x)))
        else:
            x = (r / mu - beta) / (eta2 / e_n - e_n * beta)
            t_stick = t_c * (2 / math.pi) * (math.acos(max(-1.0, min(1.0, x))) - shift) * e_n
        if t_stick <= t_c:
            u_s = -mu * v_n0 * eta2 * math.sin(t_stick)
            v_s = v_t0 - mu * beta * v_n0 * (1 - math.cos(t_stick))
        else:
            u_s = -mu * v_n0 * eta2 * math.sin(phase(t_stick))
            v_s = v_t0 - mu * beta * v_n0 * (1 - e_n * math.cos(phase(t_stick)))

        def gap(t):
            dt = t - t_stick
            return abs((u_s * math.cos(w_t * dt) - v_s / w_t * math.sin(w_t * dt)) / (mu * v_n0)) - eta2 * math.sin(
                phase(t)
            )

        t_slip = _first_upcrossing(gap, max(t_c, t_stick + 1e-9), t_f)  # stick holds until the force limit
        dt = t_slip - t_stick
        v_tf = w_t * u_s * math.sin(w_t * dt) + v_s * math.cos(w_t * dt)
        v_tf += beta * mu * v_n0 * e_n * (1 + math.cos(phase(t_slip)))
    return v_tf, -e_n * v_n0


def resolve_ball_cushion(phys: Physics, v, w, n):
    """A ball against a cushion, n the horizontal normal from the cushion to the ball centre: Stronge's compliant
    frictional impact along the 3D normal from the cushion nose (at `cushion_height`, above the ball's centre) to
    the centre (pooltool 0.6's `get_normal_3d`). Side spin slips the contact point and changes the rebound; the
    nose's height lets the rebound take off some of the ball's roll."""
    R = phys.ball.R
    drop = phys.cushion_height - R
    norm = math.sqrt(R * R + drop * drop)
    n3 = (n[0] * R / norm, n[1] * R / norm, -drop / norm)
    d = (-R * n3[0], -R * n3[1], -R * n3[2])  # centre to contact point
    cw = _cross(w, d)
    vc = (v[0] + cw[0], v[1] + cw[1], cw[2])
    vn0 = vc[0] * n3[0] + vc[1] * n3[1] + vc[2] * n3[2]
    if vn0 >= 0:
        return np.array(v, dtype=float), np.array(w, dtype=float)
    tang = (vc[0] - vn0 * n3[0], vc[1] - vn0 * n3[1], vc[2] - vn0 * n3[2])
    tmag = math.sqrt(tang[0] ** 2 + tang[1] ** 2 + tang[2] ** 2)
    t_hat = (-tang[0] / tmag, -tang[1] / tmag, -tang[2] / tmag) if tmag > 1e-12 else (0.0, 0.0, 0.0)
    vtf, vnf = stronge_compliant(-tmag, vn0, phys.ball.f_c, phys.ball.e_c, phys.omega_ratio)
    dvn = vnf - vn0
    dvt = (vtf + tmag) / 3.5
    nv = (v[0] + dvn * n3[0] + dvt * t_hat[0], v[1] + dvn * n3[1] + dvt * t_hat[1])  # the vertical part is dropped
    dw = _cross((-n3[0], -n3[1], -n3[2]), (dvt * t_hat[0], dvt * t_hat[1], dvt * t_hat[2]))
    nw = (w[0] + 2.5 / R * dw[0], w[1] + 2.5 / R * dw[1], w[2] + 2.5 / R * dw[2])
    return np.array(nv), np.array(nw)


# ---- event prediction -------------------------------------------------------------------------------------------
def _first_entry_times(A: np.ndarray, B: np.ndarray, C: np.ndarray, rad: np.ndarray) -> np.ndarray:
    """For relative motions d(t) = A t^2 + B t + C (K x 2), the first t > 0 where |d| falls through rad (inf if
    none): the smallest real positive root of |d|^2 - rad^2 where it is decreasing (companion-matrix eigenvalues,
    polished by a Newton step; a motion without relative acceleration reduces to a quadratic)."""
    a4 = (A * A).sum(1)
    a3 = 2 * (A * B).sum(1)
    a2 = (B * B).sum(1) + 2 * (A * C).sum(1)
    a1 = 2 * (B * C).sum(1)
    a0 = (C * C).sum(1) - rad * rad
    K = len(rad)
    quartic = a4 > 1e-18
    if quartic.all():
        comp = np.zeros((K, 4, 4))
        comp[:, 0, 0], comp[:, 0, 1], comp[:, 0, 2], comp[:, 0, 3] = -a3 / a4, -a2 / a4, -a1 / a4, -a0 / a4
        comp[:, 1, 0] = comp[:, 2, 1] = comp[:, 3, 2] = 1.0
        roots = np.linalg.eigvals(comp)
    else:
        roots = _roots_row_by_row(np.stack([a4, a3, a2, a1, a0], axis=1))
    t = roots.real
    t = np.where(np.abs(roots.imag) <= 1e-7 * (1 + np.abs(t)), t, np.nan)
    c4, c3, c2, c1, c0 = a4[:, None], a3[:, None], a2[:, None], a1[:, None], a0[:, None]
    f = (((c4 * t + c3) * t + c2) * t + c1) * t + c0
    df = ((4 * c4 * t + 3 * c3) * t + 2 * c2) * t + c1
    with np.errstate(divide="ignore", invalid="ignore"):
        step = f / df
    t = np.where(np.abs(step) < 1e-4, t - step, t)
    df = ((4 * c4 * t + 3 * c3) * t + 2 * c2) * t + c1
    t = np.where((t > _EPS_T) & (df < 0), t, np.inf)
    return np.min(t, axis=1)


def _roots_row_by_row(coef: np.ndarray) -> np.ndarray:
    """(K, 4) roots of the polynomials a4 t^4 + ... + a0 (rows of coef), leading coefficients below 1e-18 dropped,
    nan where a row has fewer than four: a batch with a degenerate row (no relative acceleration) goes this way."""
    roots = np.full((len(coef), 4), np.nan, dtype=complex)
    for k, coeffs in enumerate(coef):
        nz = np.nonzero(np.abs(coeffs) > 1e-18)[0]
        if len(nz) and nz[0] < 4:
            r = np.roots(coeffs[nz[0]:])
            roots[k, : len(r)] = r
    return roots


@dataclass
class Event:
    """One thing that happened in a shot: kind is ball_ball, ball_cushion, ball_pocket or transition."""

    t: float
    kind: str
    ball: str
    other: str | None = None


@dataclass
class ShotResult:
    """What one shot did, plus its timeline (event times and the states after them) for drawing frames."""

    events: list[Event] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    states: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    duration: float = 0.0
    truncated: bool = False

    @property
    def pocketed(self) -> list[tuple[str, str, float]]:
        return [(e.ball, e.other or "", e.t) for e in self.events if e.kind == "ball_pocket"]

    def positions_at(self, system: BallSystem, t: float) -> dict[str, tuple[float, float]]:
        """Where the balls of `system` (the system this shot was simulated on) were at time t of the shot."""
        k = max(0, int(np.searchsorted(self.times, t, side="right")) - 1)
        frame = system.copy()
        frame.r, frame.v, frame.w, frame.s = (x.copy() for x in self.states[k])
        frame._advance(min(t, self.duration) - self.times[k])
        return frame.positions()

    def first_ball_hit(self, cue_id: str = "cue") -> str | None:
        for e in self.events:
            if e.kind == "ball_ball" and cue_id in (e.ball, e.other):
                return e.other if e.ball == cue_id else e.ball
        return None


@dataclass(frozen=True)
class _Geometry:
    """The table's collision geometry in the arrays event prediction uses."""

    p1: np.ndarray
    seg_dir: np.ndarray
    seg_len: np.ndarray
    seg_n: np.ndarray
    targets: np.ndarray
    radii: np.ndarray
    nc: int


_GEOMETRY: dict[int, tuple[Physics, _Geometry]] = {}


def _geometry(phys: Physics) -> _Geometry:
    cached = _GEOMETRY.get(id(phys))
    if cached is not None and cached[0] is phys:
        return cached[1]
    tab, R = phys.table, phys.ball.R
    seg = tab.linear_p2 - tab.linear_p1
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    seg_dir = seg / seg_len[:, None]
    geo = _Geometry(
        p1=tab.linear_p1, seg_dir=seg_dir, seg_len=seg_len, seg_n=np.stack([-seg_dir[:, 1], seg_dir[:, 0]], axis=1),
        targets=np.vstack([tab.circular_xy, tab.pocket_xy]), radii=np.concatenate([tab.circular_r + R, tab.pocket_r]),
        nc=len(tab.circular_r),
    )
    _GEOMETRY[id(phys)] = (phys, geo)
    return geo


class BallSystem:
    """The balls on the table (ids, positions, velocities, spins, motion states) and the event-based solver."""

    def __init__(self, phys: Physics, balls: dict[str, tuple[float, float]]):
        self.phys = phys
        self.ids: list[str] = list(balls)
        n = len(self.ids)
        self.r = np.array([balls[i] for i in self.ids], dtype=float).reshape(n, 2)
        self.v = np.zeros((n, 2))
        self.w = np.zeros((n, 3))
        self.s = np.zeros(n, dtype=int)

    def copy(self) -> BallSystem:
        new = BallSystem.__new__(BallSystem)
        new.phys, new.ids = self.phys, list(self.ids)
        new.r, new.v, new.w, new.s = self.r.copy(), self.v.copy(), self.w.copy(), self.s.copy()
        return new

    def positions(self) -> dict[str, tuple[float, float]]:
        """The balls still on the table and where they are."""
        return {b: (float(self.r[i, 0]), float(self.r[i, 1])) for i, b in enumerate(self.ids) if self.s[i] != POCKETED}

    def index(self, ball_id: str) -> int:
        return self.ids.index(ball_id)

    # ---- analytic motion within a state ---------------------------------------------------------------------
    def _slip(self) -> np.ndarray:
        """Velocity of each ball's cloth contact point (zero when rolling)."""
        R = self.phys.ball.R
        u = self.v.copy()
        u[:, 0] -= R * self.w[:, 1]
        u[:, 1] += R * self.w[:, 0]
        return u

    def _motion(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A, B of r(t) = r + B t + A t^2 for every ball in its current state, and its time to the next transition.
        (Plain Python over at most ten balls: faster than numpy on arrays this small.)"""
        bp = self.phys.ball
        g, R = bp.g, bp.R
        n = len(self.s)
        A, B, trans = [[0.0, 0.0] for _ in range(n)], [[0.0, 0.0] for _ in range(n)], [math.inf] * n
        for i, (st, (vx, vy), (wx, wy, wz)) in enumerate(zip(self.s.tolist(), self.v.tolist(), self.w.tolist())):
            if st == SLIDING:
                ux, uy = vx - R * wy, vy + R * wx
                un = math.hypot(ux, uy)
                trans[i] = 2 * un / (7 * bp.u_s * g)
                B[i] = [vx, vy]
                if un > 0:
                    k = -0.5 * bp.u_s * g / un
                    A[i] = [k * ux, k * uy]
            elif st == ROLLING:
                vn = math.hypot(vx, vy)
                trans[i] = vn / (bp.u_r * g)
                if vn > 0:
                    k = -0.5 * bp.u_r * g / vn
                    A[i], B[i] = [k * vx, k * vy], [vx, vy]
            elif st == SPINNING:
                trans[i] = abs(wz) * 2 * R / (5 * bp.u_sp * g)
        return np.array(A), np.array(B), np.array(trans)

    def _advance(self, dt: float) -> None:
        """Move every ball dt along its current state's closed-form motion."""
        if dt <= 0:
            return
        bp = self.phys.ball
        if _compiled:
            kernels.advance(self.r, self.v, self.w, self.s, dt, bp.R, bp.g, bp.u_s, bp.u_r, bp.u_sp)
            return
        g, R = bp.g, bp.R
        spin_drop = 5 * bp.u_sp * g / (2 * R) * dt
        k_spin = 5 * bp.u_s * g / (2 * R) * dt
        r, v, w = self.r.tolist(), self.v.tolist(), self.w.tolist()
        for i, st in enumerate(self.s.tolist()):
            if st in (POCKETED, STATIONARY):
                continue
            wz = w[i][2]
            w[i][2] = max(wz - spin_drop, 0.0) if wz > 0 else min(wz + spin_drop, 0.0)
            vx, vy = v[i]
            if st == SLIDING:
                ux, uy = vx - R * w[i][1], vy + R * w[i][0]
                un = math.hypot(ux, uy)
                hx, hy = (ux / un, uy / un) if un > 0 else (0.0, 0.0)
                a = bp.u_s * g
                r[i] = [r[i][0] + vx * dt - 0.5 * a * dt * dt * hx, r[i][1] + vy * dt - 0.5 * a * dt * dt * hy]
                v[i] = [vx - a * dt * hx, vy - a * dt * hy]
                w[i][0] -= k_spin * hy
                w[i][1] += k_spin * hx
            elif st == ROLLING:
                vn = math.hypot(vx, vy)
                hx, hy = (vx / vn, vy / vn) if vn > 0 else (0.0, 0.0)
                a = bp.u_r * g
                r[i] = [r[i][0] + vx * dt - 0.5 * a * dt * dt * hx, r[i][1] + vy * dt - 0.5 * a * dt * dt * hy]
                v[i] = [vx - a * dt * hx, vy - a * dt * hy]
                w[i][0], w[i][1] = -v[i][1] / R, v[i][0] / R
        self.r[:], self.v[:], self.w[:] = r, v, w

    def _settle_state(self, i: int) -> None:
        """The motion state a ball's velocities imply (after a collision or a transition)."""
        R = self.phys.ball.R
        if self.s[i] == POCKETED:
            return
        speed = math.hypot(self.v[i, 0], self.v[i, 1])
        u = math.hypot(self.v[i, 0] - R * self.w[i, 1], self.v[i, 1] + R * self.w[i, 0])
        if speed < _EPS_V and math.hypot(self.w[i, 0], self.w[i, 1]) * R < _EPS_V:
            self.v[i] = 0.0
            self.w[i, :2] = 0.0
            self.s[i] = SPINNING if abs(self.w[i, 2]) > 1e-9 else STATIONARY
        elif u < _EPS_V:
            self.s[i] = ROLLING
        else:
            self.s[i] = SLIDING

    def _transition(self, i: int) -> None:
        R = self.phys.ball.R
        if self.s[i] == SLIDING:
            self.w[i, 0] = -self.v[i, 1] / R
            self.w[i, 1] = self.v[i, 0] / R
            self.s[i] = ROLLING
            if math.hypot(self.v[i, 0], self.v[i, 1]) < _EPS_V:
                self._settle_state(i)
        elif self.s[i] == ROLLING:
            self.v[i] = 0.0
            self.w[i, :2] = 0.0
            self.s[i] = SPINNING if abs(self.w[i, 2]) > 1e-9 else STATIONARY
        elif self.s[i] == SPINNING:
            self.w[i, 2] = 0.0
            self.s[i] = STATIONARY

    # ---- the event loop -------------------------------------------------------------------------------------
    def strike(self, V0: float, phi_deg: float, a: float, b: float, cue_id: str = "cue") -> None:
        """Give the cue ball the stick's impulse."""
        i = self.index(cue_id)
        self.v[i], self.w[i] = cue_strike(self.phys, V0, phi_deg, a, b)
        self.s[i] = SLIDING

    def simulate(self, record: bool = False) -> ShotResult:
        """Run until every ball is at rest or pocketed. `record` keeps the timeline for drawing frames.

        Predicted event times are absolute and cached: an event changes the motion of one or two balls, so only
        their predictions are solved again (a pair's polynomial holds until either ball's next transition)."""
        result = ShotResult()
        now = 0.0
        if record:
            result.times.append(0.0)
            result.states.append((self.r.copy(), self.v.copy(), self.w.copy(), self.s.copy()))
        n = len(self.ids)
        geo = _geometry(self.phys)
        self._trans = np.full(n, np.inf)
        self._pair = np.full((n, n), np.inf)
        self._rail = np.full(n, np.inf)
        self._rail_kind = np.zeros(n, dtype=np.int64)  # what the rail prediction is: kernels.LINEAR, ...
        self._rail_k = np.full(n, -1, dtype=np.int64)  # and which segment, jaw tip or pocket
        self._predict(list(range(n)), now, geo)
        for _ in range(MAX_EVENTS):
            t_tr, t_pair, t_rail = self._trans.min(), self._pair.min(), self._rail.min()
            best_t = min(t_tr, t_pair, t_rail)
            if not np.isfinite(best_t):
                break
            if best_t == t_tr:
                i = int(np.argmin(self._trans))
                event, changed = ("transition", i, None), [i]
            elif best_t == t_pair:
                i, j = divmod(int(np.argmin(self._pair)), n)
                event, changed = ("ball_ball", i, j), [i, j]
            else:
                i = int(np.argmin(self._rail))
                event, changed = (_RAIL_KINDS[self._rail_kind[i]], i, int(self._rail_k[i])), [i]
            self._advance(max(best_t - now, 0.0))
            now = max(now, best_t)
            self._resolve(event, now, result, geo.seg_n)
            self._predict(changed, now, geo)
            if record:
                result.times.append(now)
                result.states.append((self.r.copy(), self.v.copy(), self.w.copy(), self.s.copy()))
        else:
            result.truncated = True
            for i in range(n):
                if self.s[i] != POCKETED:
                    self.v[i] = 0.0
                    self.w[i] = 0.0
                    self.s[i] = STATIONARY
        result.duration = now
        return result

    def _predict(self, balls: list[int], now: float, geo: _Geometry) -> None:
        """Solve again the next transition, ball-ball, cushion and pocket times of `balls` (absolute times)."""
        if _compiled:
            self._predict_compiled(balls, now, geo)
            return
        R = self.phys.ball.R
        A, B, trans = self._motion()
        reach_speed = np.hypot(B[:, 0], B[:, 1])
        reach_acc = np.hypot(A[:, 0], A[:, 1])
        live = self.s != POCKETED
        mov = (self.s == SLIDING) | (self.s == ROLLING)
        for i in balls:
            self._trans[i] = now + trans[i] if live[i] else np.inf
            self._pair[i, :] = np.inf
            self._pair[:, i] = np.inf
            self._rail[i] = np.inf
        qA, qB, qC, qR, qH, qWhat = [], [], [], [], [], []  # one batch of quartics for all of them
        for i in balls:
            if not live[i]:
                continue
            # pairs with every other live ball, one of the two moving, reachable before either transitions
            cand = live & (mov | mov[i])
            cand[i] = False
            others = np.nonzero(cand)[0]
            if len(others):
                horizon = np.minimum(trans[i], trans[others])
                horizon = np.where(np.isfinite(horizon), horizon, 60.0)
                reach = (reach_speed[i] + reach_speed[others]) * horizon
                reach += (reach_acc[i] + reach_acc[others]) * horizon**2
                d = self.r[others] - self.r[i]
                near = np.hypot(d[:, 0], d[:, 1]) - 2 * R <= reach + 1e-9
                if near.any():
                    js = others[near]
                    qA.append(A[js] - A[i])
                    qB.append(B[js] - B[i])
                    qC.append(d[near])
                    qR.append(np.full(len(js), 2 * R))
                    qH.append(horizon[near])
                    qWhat += [(kernels.BALL_BALL, i, int(j)) for j in js]
            if not mov[i]:
                continue
            horizon = trans[i] if np.isfinite(trans[i]) else 60.0
            reach = reach_speed[i] * horizon + reach_acc[i] * horizon**2
            rel = self.r[i] - geo.p1
            s0 = np.einsum("kj,kj->k", rel, geo.seg_n)
            near = np.abs(s0) - R <= reach + 1e-9
            if near.any():
                ks = np.nonzero(near)[0]
                side = np.where(s0[ks] >= 0, 1.0, -1.0)
                lt = _quadratic_first_times(geo.seg_n[ks] @ A[i], geo.seg_n[ks] @ B[i], s0[ks] - side * R, side)
                ok = np.isfinite(lt) & (lt <= horizon + 1e-12)
                if ok.any():
                    tt = np.where(ok, lt, 0.0)
                    pos = self.r[i] + np.outer(tt, B[i]) + np.outer(tt * tt, A[i])
                    along = np.einsum("kj,kj->k", pos - geo.p1[ks], geo.seg_dir[ks])
                    lt = np.where(ok & (along >= 0) & (along <= geo.seg_len[ks]), lt, np.inf)
                    m = int(np.argmin(lt))
                    if np.isfinite(lt[m]):
                        self._rail[i] = now + lt[m]
                        self._rail_kind[i], self._rail_k[i] = kernels.LINEAR, int(ks[m])
            d = self.r[i] - geo.targets
            near = np.hypot(d[:, 0], d[:, 1]) - geo.radii <= reach + 1e-9
            if near.any():
                ks = np.nonzero(near)[0]
                qA.append(np.tile(A[i], (len(ks), 1)))
                qB.append(np.tile(B[i], (len(ks), 1)))
                qC.append(d[ks])
                qR.append(geo.radii[ks])
                qH.append(np.full(len(ks), horizon))
                qWhat += [(kernels.CIRCULAR, i, int(c)) if c < geo.nc else (kernels.POCKET, i, int(c) - geo.nc)
                          for c in ks]
        if not qWhat:
            return
        tt = _first_entry_times(np.vstack(qA), np.vstack(qB), np.vstack(qC), np.concatenate(qR))
        ok = tt <= np.concatenate(qH) + 1e-12
        for (kind, i, k), t, good in zip(qWhat, tt, ok):
            if not good or not np.isfinite(t):
                continue
            if kind == kernels.BALL_BALL:
                a, b = (i, k) if i < k else (k, i)
                self._pair[a, b] = min(self._pair[a, b], now + t)
            elif now + t < self._rail[i]:
                self._rail[i] = now + t
                self._rail_kind[i], self._rail_k[i] = kind, k

    def _predict_compiled(self, balls: list[int], now: float, geo: _Geometry) -> None:
        """`_predict` in numba (kernels.py), the quartics' roots still numpy's: the same floats."""
        bp = self.phys.ball
        rows, comp, quartic = kernels.predict_setup(
            self.r, self.v, self.w, self.s, np.asarray(balls, dtype=np.int64), now, self._trans, self._pair,
            self._rail, self._rail_kind, self._rail_k, geo.p1, geo.seg_dir, geo.seg_len, geo.seg_n, geo.targets,
            geo.radii, geo.nc, bp.R, bp.g, bp.u_s, bp.u_r, bp.u_sp, 2.0)
        if not len(rows):
            return
        roots = np.linalg.eigvals(comp) if quartic else _roots_row_by_row(rows[:, :5])
        kernels.predict_finish(rows, roots, now, self._pair, self._rail, self._rail_kind, self._rail_k)

    def _resolve(self, best, now: float, result: ShotResult, seg_n: np.ndarray) -> None:
        tab = self.phys.table
        kind, i, j = best
        if kind == "transition":
            self._transition(i)
            return
        if kind == "ball_ball":
            d = self.r[j] - self.r[i]
            n = d / np.linalg.norm(d)
            after = resolve_ball_ball(self.phys, self.v[i], self.w[i], self.v[j], self.w[j], n)
            self.v[i], self.w[i], self.v[j], self.w[j] = after
            self._settle_state(i)
            self._settle_state(j)
            result.events.append(Event(now, "ball_ball", self.ids[i], self.ids[j]))
            return
        if kind == "pocket":
            self.s[i] = POCKETED
            self.v[i] = 0.0
            self.w[i] = 0.0
            self.r[i] = tab.pocket_xy[j]
            result.events.append(Event(now, "ball_pocket", self.ids[i], tab.pocket_ids[j]))
            return
        if kind == "linear":
            n = seg_n[j].copy()
            if np.dot(self.r[i] - tab.linear_p1[j], n) < 0:
                n = -n
            name = tab.linear_ids[j]
        else:
            d = self.r[i] - tab.circular_xy[j]
            n = d / np.linalg.norm(d)
            name = tab.circular_ids[j]
        self.v[i], self.w[i] = resolve_ball_cushion(self.phys, self.v[i], self.w[i], n)
        self._settle_state(i)
        result.events.append(Event(now, "ball_cushion", self.ids[i], name))


def _quadratic_first_times(a: np.ndarray, b: np.ndarray, c: np.ndarray, side: np.ndarray) -> np.ndarray:
    """First t > 0 where a t^2 + b t + c = 0 while the distance shrinks (side * derivative < 0), elementwise."""
    out = np.full(a.shape, np.inf)
    lin = np.abs(a) < 1e-15
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = b * b - 4 * a * c
        sq = np.sqrt(np.maximum(disc, 0.0))
        r1 = np.where(lin, -c / b, (-b - sq) / (2 * a))
        r2 = np.where(lin, np.inf, (-b + sq) / (2 * a))
        ok = lin | (disc >= 0)
        for r in (r1, r2):
            slope = 2 * a * r + b
            good = ok & np.isfinite(r) & (r > _EPS_T) & (side * slope < 0)
            out = np.where(good & (r < out), r, out)
    return out
