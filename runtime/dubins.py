"""Vectorised Dubins path lengths from one start pose to many target locations.

The Sorter (paper section IV) needs, after every ``go.next``, the length of the
shortest "at most two turns and a straight" path from the pose the UAV will have
on arrival to *every* remaining grid cell, for up to 10^7 cells. This module
computes those lengths with numpy, block by block, with no Python loop per cell.

Reference
    L. E. Dubins, American Journal of Mathematics 79(3), 1957 (the six words);
    A. M. Shkel, V. Lumelsky, Robotics and Autonomous Systems 34, 2001;
    S. M. LaValle, Planning Algorithms, 2006, section 15.3.1;
    X.-N. Bui, J.-D. Boissonnat, P. Soueres, J.-P. Laumond, "Shortest path
    synthesis for Dubins non-holonomic robot", ICRA 1994 (free final heading).

Conventions
    Positions in metres in a local ENU frame; headings in radians,
    counter-clockwise from east (the +x axis); ``rho`` = minimum turn radius.

Words (L = left/counter-clockwise arc, R = right arc, S = straight)::

         CSC: arc, tangent line, arc            CCC: three tangent arcs
       .--.                .--.              .--.  .--.  .--.
      (  Cs )------------>( Cg )            ( Cs )( Cm )( Cg )
       '--'                '--'              '--'  '--'  '--'
      LSL, RSR: outer tangent (both arcs turn the same way)
      LSR, RSL: inner tangent, crosses between the circles; needs |Cs Cg| >= 2 rho
      LRL, RLR: only when |Cs Cg| <= 4 rho (targets close to the start)

How it is computed (geometry of the turning circles rather than the alpha/beta
formulas of the reference module, so that the tests compare two independent
derivations). Everything is expressed in the *start frame*: start at the origin
heading east, so its left/right turning circles are centred at (0, +rho) and
(0, -rho). A target P with arrival heading b (relative to the start heading) has
goal circles centred at P + rho*(-sin b, cos b) (left) and P - rho*(-sin b, cos b)
(right). For a CSC word, V = (goal centre) - (start centre) fixes the tangent
line: outer tangents are parallel to V (straight length |V|), inner tangents
are V rotated by +/- atan2(2 rho, L) with L = sqrt(|V|^2 - 4 rho^2). The two arc
angles follow from the tangent heading psi.

Free arrival heading ("Dubins to a point"): dropping the final arc of a CSC path
leaves turn + straight. The shortest such path to a point outside both start
circles is the shorter of LS and RS, the tangent from the point to a start
circle (Bui et al. 1994). A point *inside* one start circle cannot be reached by
a tangent from that circle; there the optimum is RS/LS on the other circle or a
two-arc path CC (an LSR/RSL whose straight has length 0), and both are computed
exactly. The result is the minimum over all arrival headings of the CSC words,
which is also the minimum over all six words.

Precision: the kernels run in float64 on blocks of ``BLOCK`` targets (positions
come in as float32 and are widened exactly); lengths are returned as float32 by
default, i.e. the float64 value (which matches the reference to ~1e-14) rounded
to within 6e-8 relative. float32 kernels were tried: fed with start-frame
coordinates computed in float64 (a float32 start pose alone is off by 8 mm at
150 km from the origin) they stay within 3e-7 relative on random problems but
are only ~1.3x faster, and near tangent circles the inner tangent
sqrt(|V|^2 - 4 rho^2) of a rounded |V|^2 is off by up to sqrt(6e-8)*|V|, i.e.
1e-4 relative. float64 keeps 1e-6 everywhere for that small price.
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi
BLOCK = 16384  # targets per block: a dozen float64 temporaries stay in L2

CSC_WORDS = ("LSL", "RSR", "LSR", "RSL")
CCC_WORDS = ("LRL", "RLR")
ALL_WORDS = CSC_WORDS + CCC_WORDS
WORD_SETS = {"csc": CSC_WORDS, "all": ALL_WORDS}

# Tangent circles (a straight of length 0, or a CCC with touching circles) are
# a boundary case that grid geometry hits exactly, e.g. cell offsets forming a
# 3-4-5 triangle with rho; rounding must not turn "touching" into "no path".
EPS = 1e-10
# The same for angles: an arc of 2*pi - 1e-16 is an arc of 0 that rounding
# pushed the wrong way (a U-turn and a straight would cost a spurious loop), so
# angles are wrapped into [-ANGLE_EPS, 2*pi - ANGLE_EPS) and compared with slack.
ANGLE_EPS = 1e-10


# ------------------------------------------------------------------ small helpers


def _wrap(a):
    """Angles wrapped into [-ANGLE_EPS, 2*pi - ANGLE_EPS) in place (np.mod is 10x slower)."""
    t = np.floor((a + ANGLE_EPS) * (1.0 / TWO_PI))
    t *= TWO_PI
    a -= t
    return a


def _sqrt_tangent(sq, scale: float):
    """sqrt(sq) with rounding-level negatives (> -EPS*scale) as 0 and the rest nan."""
    np.copyto(sq, np.nan, where=sq < -EPS * scale)
    np.maximum(sq, 0.0, out=sq)  # nan stays nan
    return np.sqrt(sq, out=sq)


def _arccos_tangent(c):
    """arccos(c) with |c| up to 1 + EPS clamped and beyond that nan."""
    np.copyto(c, np.nan, where=np.abs(c) > 1.0 + EPS)
    np.clip(c, -1.0, 1.0, out=c)
    return np.arccos(c, out=c)


def _start_frame(start, x, y):
    """Target coordinates relative to the start pose, start heading along +x."""
    sx, sy, sh = (float(v) for v in start)
    c, s = math.cos(sh), math.sin(sh)
    dx = np.asarray(x, dtype=np.float64) - sx
    dy = np.asarray(y, dtype=np.float64) - sy
    return c * dx + s * dy, c * dy - s * dx


def _relative_heading(start_heading, heading):
    """Arrival heading relative to the start heading, wrapped like ``_wrap``: float or array."""
    if np.ndim(heading) == 0:
        b = float(heading) - start_heading
        return b - TWO_PI * math.floor((b + ANGLE_EPS) / TWO_PI)
    return _wrap(np.asarray(heading, dtype=np.float64) - start_heading)


# -------------------------------------------------------------------- CSC words
# X, Y: targets in the start frame; b: arrival heading in the start frame;
# sb, cb: its sine and cosine. Each returns lengths in metres, nan if no path
# (np.fmin, which combines the words, ignores nan; word_lengths turns it into inf).


def _outer(vx, vy, b, left: bool, rho: float):
    """LSL (left=True) or RSR: straight |V| parallel to V; arcs start -> psi -> b.

    With t = mod(psi) the first arc, the second is mod(b - psi), so the two add
    up to b when t <= b and to b + 2 pi otherwise: one compare instead of a
    second wrap. RSR is LSL mirrored in the x axis (vy -> -vy, b -> -b).
    ``vx``, ``vy`` are scratch arrays and are overwritten.
    """
    if not left:
        np.negative(vy, out=vy)
        b = -b - TWO_PI * math.floor((ANGLE_EPS - b) / TWO_PI) if np.ndim(b) == 0 else _wrap(-b)
    t = np.arctan2(vy, vx)
    t += TWO_PI * (t < -ANGLE_EPS)  # atan2 is in [-pi, pi]
    past = t > b + ANGLE_EPS
    length = np.multiply(vx, vx, out=vx)
    length += np.multiply(vy, vy, out=vy)
    np.sqrt(length, out=length)
    length += rho * b
    length += (TWO_PI * rho) * past
    return length


def _inner(vx, vy, b, left_first: bool, rho: float):
    """LSR (left_first=True) or RSL: inner tangent, V rotated by atan2(2 rho, L).

    LSR: psi = angle(V) + atan2(2 rho, L), done as one atan2 of the rotated V;
    t = mod(psi) and q = mod(psi - b) = t - b (+ 2 pi if t < b). RSL mirrors it:
    t = mod(-psi), q = mod(b - psi) = t + b (- 2 pi if that reaches 2 pi).
    Where the circles overlap (|V| < 2 rho) the result is nan.
    """
    two_rho = 2.0 * rho
    straight = _sqrt_tangent(vx * vx + vy * vy - 4.0 * rho * rho, 4.0 * rho * rho)
    if left_first:
        t = np.arctan2(vy * straight + vx * two_rho, vx * straight - vy * two_rho)  # psi
        t += TWO_PI * (t < -ANGLE_EPS)
        arcs = 2.0 * t - b + TWO_PI * (t < b - ANGLE_EPS)
    else:
        t = np.arctan2(vx * two_rho - vy * straight, vx * straight + vy * two_rho)  # -psi
        t += TWO_PI * (t < -ANGLE_EPS)
        arcs = 2.0 * t + b - TWO_PI * (t + b >= TWO_PI - ANGLE_EPS)
    arcs *= rho
    arcs += straight
    return arcs


def _lsl(X, Y, b, sb, cb, rho):
    return _outer(X - rho * sb, Y + rho * (cb - 1.0), b, True, rho)


def _rsr(X, Y, b, sb, cb, rho):
    return _outer(X + rho * sb, Y - rho * (cb - 1.0), b, False, rho)


def _lsr(X, Y, b, sb, cb, rho):
    return _inner(X + rho * sb, Y - rho * (cb + 1.0), b, True, rho)


def _rsl(X, Y, b, sb, cb, rho):
    return _inner(X - rho * sb, Y + rho * (cb + 1.0), b, False, rho)


# -------------------------------------------------------------------- CCC words


def _three_arcs(vx, vy, b, left_first: bool, rho: float):
    """LRL (left_first=True) or RLR from V = goal centre - start centre.

    The middle circle touches both end circles, so its centre Cm is 2 rho from
    each: Cm = Cs + 2 rho * u(angle(V) +/- g), cos g = |V| / (4 rho). The sign
    picked is the one whose middle arc is longer than pi, the only CCC
    candidate for optimality (and the one the textbook formula returns).
    """
    theta = np.arctan2(vy, vx)
    g = _arccos_tangent(np.sqrt(vx * vx + vy * vy) / (4.0 * rho))  # nan: too far apart
    w1 = theta + g if left_first else theta - g  # direction Cs -> Cm
    # direction Cm -> Cg: Cg - Cm = V - 2 rho u(w1)
    w2 = np.arctan2(vy - 2.0 * rho * np.sin(w1), vx - 2.0 * rho * np.cos(w1))
    if left_first:  # heading on a left circle = position angle + pi/2
        h1, h2 = w1 + 0.5 * math.pi, w2 - 0.5 * math.pi
        arcs = _wrap(h1.copy()) + _wrap(h1 - h2) + _wrap(b - h2)
    else:
        h1, h2 = w1 - 0.5 * math.pi, w2 + 0.5 * math.pi
        arcs = _wrap(-h1) + _wrap(h2 - h1) + _wrap(h2 - b)
    length = rho * arcs
    length[np.isnan(length)] = np.inf
    return length


def _lrl(X, Y, b, sb, cb, rho):
    return _three_arcs(X - rho * sb, Y + rho * (cb - 1.0), b, True, rho)


def _rlr(X, Y, b, sb, cb, rho):
    return _three_arcs(X + rho * sb, Y - rho * (cb - 1.0), b, False, rho)


_KERNELS = {"LSL": _lsl, "RSR": _rsr, "LSR": _lsr, "RSL": _rsl, "LRL": _lrl, "RLR": _rlr}


# ------------------------------------------------------------ free arrival heading


def _tangent_parts(X, Y, left: bool, rho: float):
    """LS (left=True) or RS: ``(length, arc, straight)``, length inf inside the start circle."""
    cy = rho if left else -rho
    vx, vy = X, Y - cy
    straight = _sqrt_tangent(vx * vx + vy * vy - rho * rho, rho * rho)  # nan: inside circle
    # in the frame of the departure heading psi, V = (straight, -/+ rho)
    if left:
        psi = np.arctan2(vy * straight + vx * rho, vx * straight - vy * rho)
        arc = _wrap(psi)
    else:
        psi = np.arctan2(vy * straight - vx * rho, vx * straight + vy * rho)
        arc = _wrap(-psi)
    length = straight + rho * arc
    length[np.isnan(length)] = np.inf
    return length, arc, straight


def _tangent(X, Y, left: bool, rho: float):
    """Turn on one start circle, then the tangent straight to the point: LS or RS."""
    return _tangent_parts(X, Y, left, rho)[0]


def _two_arcs_parts(X, Y, left_first: bool, rho: float):
    """Both C C paths (first arc on a start circle, then the opposite turn): ``[(length, t, q)] * 2``.

    The second circle's centre C2 is 2 rho from the start circle centre Cs and
    rho from the point: the intersection of two circles, two solutions (nan
    where the circles do not meet).
    """
    cy = rho if left_first else -rho
    vx, vy = X, Y - cy
    dist = np.sqrt(vx * vx + vy * vy)
    theta = np.arctan2(vy, vx)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = _arccos_tangent((3.0 * rho * rho + dist * dist) / (4.0 * rho * dist))
    out = []
    for w in (theta + g, theta - g):  # direction Cs -> C2
        c2x, c2y = 2.0 * rho * np.cos(w), cy + 2.0 * rho * np.sin(w)
        wp = np.arctan2(Y - c2y, X - c2x)  # direction C2 -> point
        if left_first:  # L arc to heading w + pi/2, then R arc to heading wp - pi/2
            h1 = w + 0.5 * math.pi
            t, q = _wrap(h1.copy()), _wrap(h1 - (wp - 0.5 * math.pi))
        else:
            h1 = w - 0.5 * math.pi
            t, q = _wrap(-h1), _wrap((wp + 0.5 * math.pi) - h1)
        out.append((rho * (t + q), t, q))
    return out


def _two_arcs(X, Y, left_first: bool, rho: float):
    """Shortest C C path (first arc on a start circle, then the opposite turn) or inf."""
    best = np.full(X.shape, np.inf)
    for length, _, _ in _two_arcs_parts(X, Y, left_first, rho):
        np.fmin(best, length, out=best)  # fmin skips the nan (no intersection)
    return best


def _point_block(X, Y, rho):
    """Shortest path length to each point, arrival heading free."""
    length = np.fmin(_tangent(X, Y, True, rho), _tangent(X, Y, False, rho))
    inside_left = X * X + (Y - rho) ** 2 < rho * rho
    inside_right = X * X + (Y + rho) ** 2 < rho * rho
    if inside_left.any():  # rare: points within rho of the start (see module doc)
        i = np.flatnonzero(inside_left)
        length[i] = np.fmin(length[i], _two_arcs(X[i], Y[i], False, rho))
    if inside_right.any():
        i = np.flatnonzero(inside_right)
        length[i] = np.fmin(length[i], _two_arcs(X[i], Y[i], True, rho))
    return length


# ----------------------------------------------------------------- public API


def word_lengths(start, x, y, rho: float, heading, word: str) -> np.ndarray:
    """float64 lengths of one word (``"LSL"`` ... ``"RLR"``) to every target, inf if none.

    ``heading``: arrival heading, a float or one per target.
    """
    X, Y = _start_frame(start, x, y)
    b = _relative_heading(float(start[2]), heading)
    length = _KERNELS[word](X, Y, b, np.sin(b), np.cos(b), float(rho))
    length[np.isnan(length)] = np.inf
    return length


def _block_lengths(X, Y, b, rho, words):
    sb, cb = np.sin(b), np.cos(b)
    best = None
    for word in words:
        length = _KERNELS[word](X, Y, b, sb, cb, rho)
        best = length if best is None else np.fmin(best, length, out=best)
    return best


def dubins_lengths(
    start,
    x,
    y,
    rho: float,
    heading=0.0,
    *,
    words: str = "csc",
    bidirectional: bool = False,
    out: np.ndarray | None = None,
    dtype=np.float32,
) -> np.ndarray:
    """Shortest Dubins path length from ``start`` = (x, y, heading) to every target.

    ``x``, ``y``: target positions (arrays, metres). ``heading``: arrival heading
    in radians, a float (same for all targets), an array (one per target) or
    ``None`` (free arrival heading). ``words``: ``"csc"`` (LSL, RSR, LSR, RSL;
    the default) or ``"all"`` (adds LRL, RLR). ``bidirectional``: arrival
    heading may also be ``heading + pi`` ("parallel to a fixed direction").
    Result: lengths in metres as ``dtype`` (float32 by default), written into
    ``out`` if given.
    """
    if words not in WORD_SETS:
        raise ValueError(f"words must be one of {sorted(WORD_SETS)}")
    x = np.asarray(x)
    y = np.asarray(y)
    n = x.shape[0]
    if out is None:
        out = np.empty(n, dtype=dtype)
    rho = float(rho)
    per_target = heading is not None and np.ndim(heading) > 0
    for lo in range(0, n, BLOCK):
        hi = min(n, lo + BLOCK)
        X, Y = _start_frame(start, x[lo:hi], y[lo:hi])
        if heading is None:
            out[lo:hi] = _point_block(X, Y, rho)
            continue
        h = np.asarray(heading)[lo:hi] if per_target else heading
        b = _relative_heading(float(start[2]), h)
        length = _block_lengths(X, Y, b, rho, WORD_SETS[words])
        if bidirectional:
            b = _relative_heading(0.0, b + math.pi)
            np.fmin(length, _block_lengths(X, Y, b, rho, WORD_SETS[words]), out=length)
        out[lo:hi] = length
    return out


def free_arrival_path(start, target, rho: float):
    """``(length, word, (t, p, q))`` of the shortest path to one point, arrival heading free.

    The motion planner's counterpart of ``point_lengths`` (the same kernels, on
    one target, the same candidates): LS, RS, then the two-arc paths LR and RL
    for a point inside the right or left start circle, the first of equal
    lengths winning. ``word`` is the three-letter word the parameters belong
    to (``"LSL"`` with q = 0 for LS, ``"LSR"`` with p = 0 for LR, ...), ready
    for ``dubins_reference.sample_word``; ``p`` is in units of rho.
    """
    X, Y = _start_frame(start, np.array([float(target[0])]), np.array([float(target[1])]))
    rho = float(rho)
    candidates = []
    for left, word in ((True, "LSL"), (False, "RSR")):
        length, arc, straight = (float(v[0]) for v in _tangent_parts(X, Y, left, rho))
        if math.isfinite(length):
            candidates.append((length, word, (arc, straight / rho, 0.0)))
    # as _point_block: the two-arc paths only for a point inside the other start circle (elsewhere
    # they are never shorter, and a near miss the EPS clamp lets through would be a false short cut)
    inside = {True: bool(X[0] * X[0] + (Y[0] + rho) ** 2 < rho * rho),    # right circle: LR
              False: bool(X[0] * X[0] + (Y[0] - rho) ** 2 < rho * rho)}   # left circle: RL
    for left_first, word in ((True, "LSR"), (False, "RSL")):
        if not inside[left_first]:
            continue
        best = None
        for length, t, q in _two_arcs_parts(X, Y, left_first, rho):
            length = float(length[0])
            if math.isfinite(length) and (best is None or length < best[0]):
                best = (length, word, (float(t[0]), 0.0, float(q[0])))
        if best is not None:
            candidates.append(best)
    return min(candidates, key=lambda cand: cand[0])


def point_lengths(start, x, y, rho: float, dtype=np.float32) -> np.ndarray:
    """Shortest path length to every target with a free arrival heading."""
    return dubins_lengths(start, x, y, rho, None, dtype=dtype)
