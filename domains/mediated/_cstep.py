"""The environment's push and turn steps as one compiled function, for the learner's kernel.

``infocontrol._lean`` lets an environment hand the learner's numba loop the address of a C
function that makes a step the no-op table cannot (point 3 there). :data:`step` is that
function for :class:`~domains.mediated.env.MediatedInteractionEnv`: the frame's directions,
the push or turn (``_ccall``'s loops), the read of both bodies, the observation, reach and
success -- ``MediatedInteractionEnv._advance`` for a push or a turn, the same arithmetic in the
same order. Python's ``math.hypot`` is not libm's ``hypot``: :func:`hypot` is CPython's own
algorithm (``vector_norm`` in ``Modules/mathmodule.c``: power-of-two scaling, exact squares,
compensated sum, one correction of the square root). The environment uses the function only
after a probe of every frame and action kind gave bit-identical steps
(``steptable.compiled_step``). It imports only the modules below the environment (``spec``,
``frames``, ``_ccall``), never ``env``.

State, in the table's environment part (``itab[I_SIZE:]``, and ``ftab`` from ``itab[J_F]``):
the five points and the hook's angle, the current observation, the constants of the episode
(handles, frame, geometry) and a log of the steps made, which the environment turns into its
physics history when it adopts them.
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import carray, cfunc, njit, types
from numba.extending import intrinsic

from infocontrol import _lean as L

from . import _ccall
from .frames import _EPS, _Q_INDEX, push_vector
from .spec import _OBS_PICK, N_ACTIONS

_push_vector = njit(cache=True)(push_vector)  # the env's own Python, compiled

LOG = 128  # steps logged per table; the step is left to Python when the log is full

# Int slots, from L.I_SIZE on.
J_F = 0  # index in ftab of the float part
J_FN = 1  # address of _ccall's function table
J_SPACE, J_STATIC, J_DISC, J_HOOK = 2, 3, 4, 5
J_IO, J_IX, J_IY, J_FIXED = 6, 7, 8, 9  # frame point indices (J_IY -1: none); 1: fixed frame
J_N_PUSH, J_N_SETTLE, J_SUBSTEPS, J_GOAL_DIST = 10, 11, 12, 13
J_PICK, J_NOOP, J_IN_GOAL, J_N_LOG = 14, 15, 16, 17
J_MASKS = 18  # 16 no-op masks, by the set of objects out of reach
J_TURN = J_MASKS + 16  # per action: the turn's hook point (0 H, 1 K, 2 E) or -1
J_LOG = J_TURN + N_ACTIONS  # the executed action of each logged step
J_SIZE = J_LOG + LOG

# Float slots, from itab[J_F] on.
S_STATE = 0  # disc, tip, corner, end, hook centre (x, y each), hook angle
S_OBS = 11  # the current observation (12 slots)
S_LOCAL = 23  # picking points in the body frames, picks 0..4 (x, y each)
S_FORCE, S_REACH2, S_GOAL2, S_GOAL_REWARD, S_DT = 33, 34, 35, 36, 37
S_TORQUE = 38  # the turn torques about H, K, E
S_FIXED = 41  # a fixed frame's (e1x, e1y, e2x, e2y)
S_SIGN = 45  # per action: the turn's sign
S_LOG = S_SIGN + N_ACTIONS  # (fx, fy) of each logged push
S_SIZE = S_LOG + 2 * LOG

_DBL_MIN = 2.2250738585072014e-308
_SPLIT = 134217729.0  # 2**27 + 1, Veltkamp's constant


@njit(cache=True)
def _two_product(a, b):
    # Dekker: hi = fl(a * b) and lo the exact rest, as the fma that CPython's dl_mul uses.
    hi = a * b
    t = _SPLIT * a
    ah = t - (t - a)
    al = a - ah
    t = _SPLIT * b
    bh = t - (t - b)
    bl = b - bh
    lo = ((ah * bh - hi) + ah * bl + al * bh) + al * bl
    return hi, lo


@njit(cache=True)
def _norm(x, y, top):
    # vector_norm for two non-negative values, top = max(x, y) > 0 and normal
    _, e = math.frexp(top)
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (x, y):
        v *= scale  # lossless
        hi, lo = _two_product(v, v)
        s = csum + hi  # dl_fast_sum(csum, hi)
        frac2 += (csum - s) + hi
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _two_product(-h, h)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    v = csum - 1.0 + (frac1 + frac2)
    h += v / (2.0 * h)  # differential correction
    return h / scale


@njit(cache=True)
def hypot(x, y):
    """``math.hypot(x, y)`` of CPython (3.11+), bit for bit (libm's ``hypot`` is not).

    Examples
    --------
    >>> import math
    >>> from domains.mediated._cstep import hypot
    >>> hypot(3.0, 4.0)
    5.0
    >>> hypot(0.1, 0.7) == math.hypot(0.1, 0.7)
    True
    """
    x, y = abs(x), abs(y)
    top = 0.0
    if x > top:
        top = x
    if y > top:
        top = y
    if math.isinf(top):
        return top
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if top == 0.0:
        return top
    _, e = math.frexp(top)
    if e < -1023:  # subnormal: CPython rescales first
        return _DBL_MIN * _norm(x / _DBL_MIN, y / _DBL_MIN, top / _DBL_MIN)
    return _norm(x, y, top)


@njit(cache=True)
def _base(i, f, b):
    # O, D, H, K, E from the state at f[b]
    if i == 0:
        return 0.0, 0.0
    return f[b + 2 * i - 2], f[b + 2 * i - 1]


@njit(cache=True)
def _point(i, k, f, b):
    """Salient point ``i`` (``frames.POINTS`` order) for pick ``k``, from the state at f[b]."""
    if i <= 4:
        return _base(i, f, b)
    if i == 5:  # centroid: the disc's for the disc, the hook's centre for a hook pick
        if k <= 1:
            return _base(k, f, b)
        return f[b + 8], f[b + 9]
    if i == 6:  # fixpoint
        return _base(k, f, b)
    if i == 7:  # next fixpoint: E -> K -> H -> E
        return _base(_Q_INDEX[k], f, b)
    if i == 8:
        return 1.0, 0.0
    return 0.0, 1.0


@njit(cache=True)
def _directions(io, ix, iy, k, f, b, body_angle):
    """``Frame.directions`` for pick ``k``."""
    ox, oy = _point(io, k, f, b)
    px, py = _point(ix, k, f, b)
    ax, ay = px - ox, py - oy
    norm = hypot(ax, ay)
    if norm < _EPS:
        ax, ay = math.cos(body_angle), math.sin(body_angle)
    else:
        ax, ay = ax / norm, ay / norm
    if iy >= 0:
        qx, qy = _point(iy, k, f, b)
        bx, by = qx - ox, qy - oy
        norm = hypot(bx, by)
        if norm >= _EPS:
            bx, by = bx / norm, by / norm
            if abs(ax * by - ay * bx) >= _EPS:
                return ax, ay, bx, by
    return ax, ay, -ay, ax


@intrinsic
def _u64_pointer(typingctx, address):
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.IntType(64).as_pointer())

    return types.CPointer(types.uint64)(types.int64), codegen


@njit(cache=True)
def _make(a, f, it, obs):
    j = L.I_SIZE
    b = it[j + J_F]
    if it[j + J_IN_GOAL] or it[j + J_N_LOG] >= LOG:
        return -1
    fp = carray(_u64_pointer(it[j + J_FN]), (len(_ccall.FUNCTIONS),))
    space, disc, hook = it[j + J_SPACE], it[j + J_DISC], it[j + J_HOOK]
    k = 1 + (a - 1) // 4
    point = it[j + J_TURN + a]
    n_log = it[j + J_N_LOG]
    if point < 0:  # a push along the frame's direction (a - 1) % 4
        if it[j + J_FIXED]:
            e1x, e1y = f[b + S_FIXED], f[b + S_FIXED + 1]
            e2x, e2y = f[b + S_FIXED + 2], f[b + S_FIXED + 3]
        else:
            if k == 1:
                body_angle = _ccall._call_d_p(fp[_ccall._ANGLE], disc)
            else:
                body_angle = f[b + S_STATE + 10]
            e1x, e1y, e2x, e2y = _directions(it[j + J_IO], it[j + J_IX], it[j + J_IY], k, f,
                                             b + S_STATE, body_angle)  # fmt: skip
        fx, fy = _push_vector(f[b + S_FORCE], (a - 1) % 4, e1x, e1y, e2x, e2y)
        dx, dy, hx, hy, angle = _ccall.push(
            fp, space, disc, hook, hook if k > 1 else disc, f[b + S_LOCAL + 2 * k],
            f[b + S_LOCAL + 2 * k + 1], fx, fy, it[j + J_N_PUSH], it[j + J_N_SETTLE], f[b + S_DT]
        )  # fmt: skip
        f[b + S_LOG + 2 * n_log] = fx
        f[b + S_LOG + 2 * n_log + 1] = fy
    else:  # a turn about hook point `point`
        n = it[j + J_SUBSTEPS]
        dx, dy, hx, hy, angle = _ccall.turn(
            fp, space, it[j + J_STATIC], disc, hook, f[b + S_LOCAL + 4 + 2 * point],
            f[b + S_LOCAL + 5 + 2 * point], f[b + S_SIGN + a] * f[b + S_TORQUE + point],
            it[j + J_N_PUSH] * n, it[j + J_N_SETTLE] * n, f[b + S_DT] / n
        )  # fmt: skip
    it[j + J_LOG + n_log] = a
    it[j + J_N_LOG] = n_log + 1
    # MediatedInteractionEnv._read_state
    c, s = math.cos(angle), math.sin(angle)
    h = b + S_LOCAL + 4  # H, K, E in the hook's frame
    tip_x, tip_y = hx + c * f[h] - s * f[h + 1], hy + s * f[h] + c * f[h + 1]
    corner_x, corner_y = hx + c * f[h + 2] - s * f[h + 3], hy + s * f[h + 2] + c * f[h + 3]
    end_x, end_y = hx + c * f[h + 4] - s * f[h + 5], hy + s * f[h + 4] + c * f[h + 5]
    state = (dx, dy, tip_x, tip_y, corner_x, corner_y, end_x, end_y, hx, hy, angle)
    for i in range(11):
        f[b + S_STATE + i] = state[i]
    o = b + S_OBS
    f[o] = hypot(tip_x - dx, tip_y - dy)
    f[o + 1] = hypot(corner_x - dx, corner_y - dy)
    f[o + 2] = hypot(end_x - dx, end_y - dy)
    f[o + 3] = hypot(tip_x, tip_y)
    f[o + 4] = hypot(corner_x, corner_y)
    f[o + 5] = hypot(end_x, end_y)
    n_obs = it[L.I_N_OBS]
    if it[j + J_GOAL_DIST]:
        f[o + 11] = hypot(dx, dy)
    d2 = dx * dx + dy * dy
    r2 = f[b + S_REACH2]
    out = ((0 if d2 <= r2 else 1)
           | (0 if tip_x * tip_x + tip_y * tip_y <= r2 else 2)
           | (0 if corner_x * corner_x + corner_y * corner_y <= r2 else 4)
           | (0 if end_x * end_x + end_y * end_y <= r2 else 8))  # fmt: skip
    noop = it[j + J_MASKS + out]
    in_goal = d2 <= f[b + S_GOAL2]
    it[j + J_NOOP] = noop
    it[j + J_IN_GOAL] = 1 if in_goal else 0
    it[j + J_PICK] = k
    it[L.I_NOOP_MASK] = 0 if in_goal else noop
    for i in range(5):
        f[o + _OBS_PICK + i] = 1.0 if i == k else 0.0
    for i in range(n_obs):
        obs[i] = f[o + i]
        f[L.F_OBS + i] = f[o + i]
    f[L.F_OBS + _OBS_PICK + k] = 0.0
    f[L.F_OBS + _OBS_PICK] = 1.0
    if in_goal:
        f[L.F_REWARD] = f[b + S_GOAL_REWARD]
        return 1
    f[L.F_REWARD] = 0.0
    return 2 if it[L.I_STEPS] + 1 >= it[L.I_MAX_STEPS] else 0


_SIGNATURE = types.int64(
    types.int64, types.CPointer(types.float64), types.CPointer(types.int64),
    types.CPointer(types.float64),
)  # fmt: skip


@cfunc(_SIGNATURE, cache=True)
def step(a, ftab, itab, obs):
    """The C-callable step (``infocontrol._lean``, point 3); see :func:`_make`."""
    it = carray(itab, (L.I_SIZE + J_SIZE,))
    f = carray(ftab, (it[L.I_SIZE + J_F] + S_SIZE,))
    return _make(a, f, it, carray(obs, (it[L.I_N_OBS],)))
