r"""Scalar reference Dubins paths: one plain-Python function per path word.

Used by the tests (as the independent check of the vectorised kernels in
``runtime/dubins.py``) and by the motion planner (``sample_path`` turns the best
word into waypoints). Nothing here is vectorised on purpose: it is the textbook,
written so that it can be read next to the references.

References
    L. E. Dubins, "On curves of minimal length with a constraint on average
    curvature ...", American Journal of Mathematics 79(3), 1957.
    A. M. Shkel and V. Lumelsky, "Classification of the Dubins set",
    Robotics and Autonomous Systems 34, 2001 (the alpha/beta/d formulas).
    S. M. LaValle, Planning Algorithms, Cambridge, 2006, section 15.3.1.

Conventions
    A pose is ``(x, y, heading)``: metres in a local ENU frame, heading in
    radians counter-clockwise from east (x axis). ``rho`` is the minimum turn
    radius. L = turn left (counter-clockwise), R = turn right, S = straight.

The six words, drawn as the turning circles they use::

    LSL  (L)=======(L)  outer tangent, both arcs counter-clockwise
    RSR  (R)=======(R)  outer tangent, both arcs clockwise
    LSR  (L)===\===(R)  inner tangent, crosses between the circles
    RSL  (R)===/===(L)  (inner tangents need the centres >= 2 rho apart)
    LRL  (L)(R)(L)      three tangent circles, middle arc longer than pi
    RLR  (R)(L)(R)      (centres <= 4 rho apart: goals near the start)

For the normalised problem the start is moved to the origin, the line to the
goal is rotated onto the x axis and lengths are divided by ``rho``; then
``alpha`` / ``beta`` are the start / goal headings relative to that line and
``d`` the scaled distance. Each word function returns the segment parameters
``(t, p, q)`` (turn angles in radians, straight length in units of ``rho``) or
``None`` when the word has no solution. The path length is ``rho*(t+p+q)``.
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi
# Tangent circles (straight of length 0, e.g. an S-curve onto a grid cell whose
# offsets form a 3-4-5 triangle with rho) make p_sq exactly 0 in theory and
# -1e-16 after rounding; accept that much instead of losing the word.
EPS = 1e-10
# Likewise an arc that should be 0 must not come out as a full turn of
# 2*pi - 1e-16 (e.g. a U-turn followed by a straight): angles are wrapped into
# [-ANGLE_EPS, 2*pi - ANGLE_EPS) instead of [0, 2*pi).
ANGLE_EPS = 1e-10

CSC_WORDS = ("LSL", "RSR", "LSR", "RSL")
CCC_WORDS = ("LRL", "RLR")
ALL_WORDS = CSC_WORDS + CCC_WORDS


def mod2pi(angle: float) -> float:
    """Angle wrapped into [-ANGLE_EPS, 2*pi - ANGLE_EPS): a near-full turn is no turn."""
    return angle - TWO_PI * math.floor((angle + ANGLE_EPS) / TWO_PI)


def _sqrt_or_none(p_sq: float, d: float):
    """sqrt(p_sq), 0 for a rounding-level negative, None for a real negative."""
    if p_sq < -EPS * (1.0 + d * d):
        return None
    return math.sqrt(max(p_sq, 0.0))


def _acos_or_none(c: float):
    """acos(c), clamped for |c| a rounding error above 1, None beyond that."""
    if abs(c) > 1.0 + EPS:
        return None
    return math.acos(max(-1.0, min(1.0, c)))


# --------------------------------------------------------------------------- words
# Shkel & Lumelsky 2001, table 1; sa = sin(alpha), cb = cos(beta), and so on.


def lsl(alpha: float, beta: float, d: float):
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    p = _sqrt_or_none(2.0 + d * d - 2.0 * math.cos(alpha - beta) + 2.0 * d * (sa - sb), d)
    if p is None:
        return None
    tmp = math.atan2(cb - ca, d + sa - sb)
    return mod2pi(tmp - alpha), p, mod2pi(beta - tmp)


def rsr(alpha: float, beta: float, d: float):
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    p = _sqrt_or_none(2.0 + d * d - 2.0 * math.cos(alpha - beta) + 2.0 * d * (sb - sa), d)
    if p is None:
        return None
    tmp = math.atan2(ca - cb, d - sa + sb)
    return mod2pi(alpha - tmp), p, mod2pi(tmp - beta)


def lsr(alpha: float, beta: float, d: float):
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    p = _sqrt_or_none(-2.0 + d * d + 2.0 * math.cos(alpha - beta) + 2.0 * d * (sa + sb), d)
    if p is None:
        return None
    tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
    return mod2pi(tmp - alpha), p, mod2pi(tmp - beta)


def rsl(alpha: float, beta: float, d: float):
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    p = _sqrt_or_none(-2.0 + d * d + 2.0 * math.cos(alpha - beta) - 2.0 * d * (sa + sb), d)
    if p is None:
        return None
    tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
    return mod2pi(alpha - tmp), p, mod2pi(beta - tmp)


def rlr(alpha: float, beta: float, d: float):
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    middle = _acos_or_none((6.0 - d * d + 2.0 * math.cos(alpha - beta) + 2.0 * d * (sa - sb)) / 8.0)
    if middle is None:
        return None
    p = mod2pi(TWO_PI - middle)  # the middle arc is the long one (> pi)
    t = mod2pi(alpha - math.atan2(ca - cb, d - sa + sb) + p / 2.0)
    return t, p, mod2pi(alpha - beta - t + p)


def lrl(alpha: float, beta: float, d: float):
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    middle = _acos_or_none((6.0 - d * d + 2.0 * math.cos(alpha - beta) + 2.0 * d * (sb - sa)) / 8.0)
    if middle is None:
        return None
    p = mod2pi(TWO_PI - middle)
    t = mod2pi(-alpha - math.atan2(ca - cb, d + sa - sb) + p / 2.0)
    return t, p, mod2pi(beta - alpha - t + p)


WORD_FUNCTIONS = {"LSL": lsl, "RSR": rsr, "LSR": lsr, "RSL": rsl, "LRL": lrl, "RLR": rlr}


# ------------------------------------------------------------------ poses to words


def normalise(start, end, rho: float):
    """``(alpha, beta, d)`` of the normalised problem for two poses."""
    dx, dy = end[0] - start[0], end[1] - start[1]
    d = math.hypot(dx, dy) / rho
    theta = mod2pi(math.atan2(dy, dx)) if d > 0.0 else 0.0
    return mod2pi(start[2] - theta), mod2pi(end[2] - theta), d


def word_parameters(start, end, rho: float, word: str):
    """Segment parameters ``(t, p, q)`` of one word between two poses, or None."""
    return WORD_FUNCTIONS[word](*normalise(start, end, rho))


def word_length(start, end, rho: float, word: str) -> float:
    """Length in metres of one word between two poses (``inf`` if it has no solution)."""
    params = word_parameters(start, end, rho, word)
    return math.inf if params is None else rho * sum(params)


def shortest_path(start, end, rho: float, words=ALL_WORDS):
    """``(length, word, (t, p, q))`` of the shortest of ``words`` (first word wins ties)."""
    best = (math.inf, None, None)
    problem = normalise(start, end, rho)  # the same for every word: once (the motion planner's per-visit cost)
    for word in words:
        params = WORD_FUNCTIONS[word](*problem)
        if params is not None and rho * sum(params) < best[0]:
            best = (rho * sum(params), word, params)
    return best


def shortest_length(start, end, rho: float, words=ALL_WORDS) -> float:
    """Length in metres of the shortest of ``words``."""
    return shortest_path(start, end, rho, words)[0]


# ----------------------------------------------------------------------- sampling


def _advance(pose, segment: str, length: float, rho: float):
    """Pose after driving ``length`` metres along one segment type from ``pose``."""
    x, y, h = pose
    if segment == "S":
        return x + length * math.cos(h), y + length * math.sin(h), h
    turn = length / rho if segment == "L" else -length / rho
    # exact circle arc; the centre is rho to the left (L) or right (R) of the pose
    side = 1.0 if segment == "L" else -1.0
    cx, cy = x - side * rho * math.sin(h), y + side * rho * math.cos(h)
    h2 = h + turn
    return cx + side * rho * math.sin(h2), cy - side * rho * math.cos(h2), h2


def sample_word(start, word: str, params, rho: float, step: float) -> np.ndarray:
    """Waypoints ``(x, y, heading)`` every ``step`` metres along a word, end pose included."""
    if step <= 0.0:
        raise ValueError("step must be positive")
    lengths = [rho * v for v in params]
    total = sum(lengths)
    n = int(math.floor(total / step))
    samples = [s * step for s in range(n + 1)]
    if not samples or total - samples[-1] > 1e-9 * max(1.0, total):
        samples.append(total)
    points = []
    seg_start_pose, seg_start_s, seg = tuple(start), 0.0, 0
    for s in samples:
        while seg < 2 and s > seg_start_s + lengths[seg]:
            seg_start_pose = _advance(seg_start_pose, word[seg], lengths[seg], rho)
            seg_start_s += lengths[seg]
            seg += 1
        points.append(_advance(seg_start_pose, word[seg], s - seg_start_s, rho))
    out = np.array(points, dtype=np.float64)
    out[:, 2] = np.mod(out[:, 2], TWO_PI)
    return out


def sample_path(start, end, rho: float, step: float, words=ALL_WORDS) -> np.ndarray:
    """Waypoints ``(x, y, heading)`` of the shortest Dubins path, ``step`` metres apart.

    Raises ``ValueError`` if none of ``words`` connects the poses (only possible
    with a restricted word set, e.g. CCC only).
    """
    length, word, params = shortest_path(start, end, rho, words)
    if word is None:
        raise ValueError("no path among the given words")
    return sample_word(start, word, params, rho, step)
