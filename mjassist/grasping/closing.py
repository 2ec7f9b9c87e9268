"""Where two closing fingertips meet the sensed surface: the near face and the facing far face
along a closing line, found among the surface features (vectorised over many lines at once).

A line starts at ``origin`` (a fingertip centre, or a point near the surface) and runs along the
unit ``direction`` toward where the other fingertip will be. Features within ``width_m`` of the
line count as on it. The near contact is the feature on the line facing back along it (its
normal opposes the direction) closest to where the fingertip's surface would touch; the far
contact is the first feature beyond it facing forward (its normal along the direction), within
the gripper's stroke. The fingertip radius, the stroke and the palm's height come from the
``Hand`` passed in (the scene's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from mjassist.arrays import BoolArray, FloatArray, IntArray
from mjassist.grasping.grasps import OPENING_MARGIN_M
from mjassist.hands.hand import Hand
from mjassist.perception.features import SurfaceFeatures

LINE_WIDTH_M = 0.002  # a feature this close to the line is on it (the scan's point spacing ~1 mm)
FACING_COS = np.cos(np.deg2rad(70.0))  # a face "faces" the line if its normal is within 70 deg
NOTCH_FACE_MARGIN_M = 0.003  # sensed points this close (along the closing axis) to a contact are on its face


@dataclass(frozen=True)
class ClosingContacts:
    """Per line (m,): ``found`` whether both contacts exist; ``near_s``/``far_s`` their
    distances along the line from the origin, m; ``near``/``far`` feature indices (-1 if none)."""

    found: BoolArray
    near_s: FloatArray
    far_s: FloatArray
    near: IntArray
    far: IntArray


def closing_contacts(
    features: SurfaceFeatures,
    origins: FloatArray,
    directions: FloatArray,
    *,
    hand: Hand,
    near_window_m: tuple[float, float] = (-0.01, 0.02),
    width_m: float = LINE_WIDTH_M,
) -> ClosingContacts:
    """Contacts along lines ``origins`` (m, 2) + s ``directions`` (m, 2, unit).

    The near contact is sought with s in ``near_window_m`` (nearest to s = ``hand``'s fingertip
    radius, where a fingertip centred at the origin would touch); the far one beyond it, no
    farther than the hand's largest aperture allows (and no nearer than its smallest). Candidate
    features come from a k-d tree ball around each searched stretch of line, so the cost grows
    with the features near the lines, not with all of them."""
    m = len(origins)
    found = np.zeros(m, bool)
    near_s, far_s = np.full(m, np.nan), np.full(m, np.nan)
    near, far = np.full(m, -1, np.int64), np.full(m, -1, np.int64)
    if m == 0 or len(features) == 0:
        return ClosingContacts(found, near_s, far_s, near, far)
    tree = cKDTree(features.points)
    lo, hi = near_window_m
    line, feat, s, facing = _on_line(
        features, tree, origins, directions, (lo + hi) / 2, (hi - lo) / 2, width_m
    )
    ok = np.flatnonzero((facing <= -FACING_COS) & (s >= lo) & (s <= hi))
    radius, (min_aperture, max_aperture) = hand.fingertip_radius_m, hand.aperture_range_m
    k = ok[_first_index(line[ok], np.abs(s[ok] - radius))]
    near[line[k]], near_s[line[k]] = feat[k], s[k]
    has_near = np.flatnonzero(near >= 0)
    max_gap = max_aperture - 2.0 * radius - 2.0 * OPENING_MARGIN_M
    min_gap = min_aperture - 2.0 * radius
    o = origins[has_near] + near_s[has_near, None] * directions[has_near]
    line, feat, gap, facing = _on_line(
        features, tree, o, directions[has_near], (min_gap + max_gap) / 2.0, (max_gap - min_gap) / 2.0, width_m
    )
    ok = np.flatnonzero((facing >= FACING_COS) & (gap >= min_gap) & (gap <= max_gap))
    k = ok[_first_index(line[ok], gap[ok])]
    rows = has_near[line[k]]
    far[rows], far_s[rows] = feat[k], near_s[rows] + gap[k]
    found = far >= 0
    near[~found], near_s[~found] = -1, np.nan
    return ClosingContacts(found, near_s, far_s, near, far)


def _on_line(
    features: SurfaceFeatures,
    tree: cKDTree,
    origins: FloatArray,
    directions: FloatArray,
    mid_s: float,
    half_length: float,
    width_m: float,
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """(line, feature) pairs within ``width_m`` of each line's stretch ``mid_s +- half_length``,
    with the feature's distance s along the line and its normal's cosine to the direction."""
    centres = origins + mid_s * directions
    pairs = cKDTree(centres).sparse_distance_matrix(
        tree, np.hypot(half_length, width_m), output_type="ndarray"
    )
    line, feat = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    rel = features.points[feat] - origins[line]
    d = directions[line]
    s = rel[:, 0] * d[:, 0] + rel[:, 1] * d[:, 1]
    perp = np.abs(rel[:, 0] * d[:, 1] - rel[:, 1] * d[:, 0])
    nrm = features.normals[feat]
    facing = nrm[:, 0] * d[:, 0] + nrm[:, 1] * d[:, 1]
    keep = perp <= width_m
    return line[keep], feat[keep], s[keep], facing[keep]


def _first_index(line: IntArray, cost: FloatArray) -> IntArray:
    """Index (into the pair arrays) of each line's cheapest pair, lines in ascending order."""
    order = np.lexsort((cost, line))
    first = np.flatnonzero(np.r_[True, line[order][1:] != line[order][:-1]]) if len(order) else order
    return order[first]


def cone_angles(features: SurfaceFeatures, contacts: ClosingContacts, directions: FloatArray) -> FloatArray:
    """(m, 2) angles (rad) between the closing force at each contact and that face's inward
    normal: the friction-cone test is both <= atan(mu). NaN where no contacts were found."""
    out = np.full((len(directions), 2), np.nan)
    ok = contacts.found
    if not ok.any():
        return out
    nrm = features.normals
    d = directions[ok]
    # At the near face the finger pushes along +d into an inward normal -n; at the far face
    # the other finger pushes along -d into -n, i.e. n should lie along +d.
    cos_near = -np.einsum("mi,mi->m", nrm[contacts.near[ok]], d)
    cos_far = np.einsum("mi,mi->m", nrm[contacts.far[ok]], d)
    out[ok] = np.arccos(np.clip(np.stack([cos_near, cos_far], -1), -1.0, 1.0))
    return out


def enclosure_notch_m(features: SurfaceFeatures, contacts: FloatArray, theta: float, *, hand: Hand) -> float:
    """How deep (m) the sensed surface between two contacts (2, 2) dips below its convex cap,
    on the hand's side of the closing line of a hand at angle ``theta``, up to the height of
    ``hand``'s palm underside (what the fingers can wrap).

    One convex object shows a convex profile between its contacts; two touching objects show a
    notch at their seam. The sensor cannot see the touching faces, so this is the only sign that
    a closing line encloses two objects (which closes on both and holds neither)."""
    c = np.array([np.cos(theta), np.sin(theta)])  # closing axis
    u = np.array([-np.sin(theta), np.cos(theta)])  # toward the palm
    rel = features.points - contacts[0]
    t, h = rel @ c, rel @ u
    span = float((contacts[1] - contacts[0]) @ c)
    h_line = float((contacts[1] - contacts[0]) @ u)
    # Points on the contact faces themselves scatter in t by the sensing noise; leave them out.
    inner = (t > NOTCH_FACE_MARGIN_M) & (t < span - NOTCH_FACE_MARGIN_M)
    between = inner & (h > min(0.0, h_line) - 0.002) & (h < hand.palm_bottom_m)
    if not between.any():
        return 0.0
    pts = np.vstack([[0.0, 0.0], np.column_stack([t[between], h[between]]), [span, h_line]])
    try:
        hull = ConvexHull(pts)
    except QhullError:  # every point on one line: no dip
        return 0.0
    # Facets n . x + b = 0 with outward n; the upper ones (n_h > 0) bound the cap from above, and
    # a point's depth below the cap is its smallest vertical distance to their lines.
    eq = hull.equations[hull.equations[:, 1] > 1e-9]
    depth = -(pts @ eq[:, :2].T + eq[:, 2]) / eq[:, 1]
    return float(np.max(np.min(depth, axis=1)))
