"""Where the Bitmask march takes samples to lie on one surface (bitmask.py's docstring): consecutive
samples on one plane, or on two planes meeting between them, cover the sectors between them
(connect), and the surface at the frame's border continues past it, flat (continuation_boundary).
"""

from __future__ import annotations

import numpy as np

from .sectors import CONNECT_FLOOR, CONNECT_TOLERANCE, sector


def plane_slopes(frame, inverse, offset, pixels=None) -> np.ndarray:
    """(2, K) float32: how f (1 / key; the key for an orthographic camera) changes per column and
    per row on the tangent plane n . p = n . p_pixel of each padded pixel given (default: all).

    With p = inverse @ q - offset and k = inverse^T n, the plane is k . q = n . p_pixel + n . offset
    = D. Perspective, q = (c w, r w, w): 1 / w = (k0 c + k1 r + k2) / D, slopes k0 / D, k1 / D.
    Orthographic, q = (c, r, key): key = (D - k0 c - k1 r) / k2, slopes -k0 / k2, -k1 / k2.
    A plane through the eye (D = 0) or edge-on (k2 = 0) has none; they and background pixels are
    NaN, never one surface."""
    g = frame.g
    take = (lambda a: a) if pixels is None else (lambda a: a.take(pixels, axis=-1))
    normal = take(g.normal_pad)
    # einsum, not @: BLAS would start threads of its own inside forked workers (kernel.py)
    k = np.einsum("ci,cp->ip", inverse.astype(np.float32), normal)      # (3, K)
    with np.errstate(divide="ignore", invalid="ignore"):
        if frame.orthographic:
            slopes = k[:2] / -k[2]
        else:
            plane = np.einsum("cp,cp->p", normal, take(g.position_pad)) \
                + np.einsum("c,cp->p", offset.astype(np.float32), normal)
            slopes = k[:2] / plane
    slopes[:, ~np.isfinite(take(frame.key_pad))] = np.nan
    slopes[~np.isfinite(slopes)] = np.nan            # NaN, not inf: inf x 0 would warn at every step
    return slopes


def connect_samples(ctx, b, pix, key_s, front, low, high, above) -> None:
    """Widen [low, high] to the last sample's front where the surface runs on between the last
    sample and this one: where a slab of fixed thickness leaves gaps (a facade or a floor seen at a
    grazing angle, whose samples lie far apart in depth; the corner where a street meets a facade).
    Then this step's sample becomes the last one.

    On a plane, f = 1 / key (the key itself for an orthographic camera) is affine in the pixel's
    (col, row), so each sample's tangent plane (ctx.plane_slope) gives f along the screen segment
    between the two pixels. The difference of the two planes' f (this one's less the last one's)
    is affine too: at the last pixel it is this plane's miss of the last f, at this pixel minus the
    last plane's miss of this f. The planes meet on the segment (a crease: the two sides of a
    corner) when the two ends differ in sign; it is one plane when both are ~0, so their product
    may exceed 0 by (CONNECT_TOLERANCE x the change of f between the samples, and a float32
    floor, and the input positions' own rounding)^2, all relative to f. Only samples whose range
    does not already reach the last front, and that lie above the receiver's tangent plane
    (`above`: the others cover nothing), are tested. Background samples are NaN: never one
    surface.

    What the two samples do not show stays a guess: a floor sample before a rail floating above
    the floor and one on the rail's face meet in a crease between them, so the gap under the rail
    is closed where no step falls in it (thickness says what lies behind a surface, not under)."""
    gap = np.flatnonzero(((b.front1 < low) | (b.front1 > high)) & above)
    if gap.size:
        # this sample's pixel and the last one's side by side, (2, k): one call per step for both
        # (a few thousand samples a tile, where each numpy call's own cost is most of its time)
        pixels = np.stack([pix.ravel().take(gap), b.pix1.ravel().take(gap)])
        f = np.stack([key_s.ravel().take(gap), ctx.key.take(pixels[1])])
        # the keys' own rounding (the input positions', in camera units) in f
        rounding = np.float32(ctx.frame.g.plane_floor * ctx.frame.camera_scale)
        if not ctx.frame.orthographic:
            f = np.reciprocal(f)
            rounding = rounding * f[1] * f[1]
        rows, cols = np.divmod(pixels, ctx.frame.padded_width)
        dcol = (cols[1] - cols[0]).astype(np.float32)                 # this pixel -> the last one
        drow = (rows[1] - rows[0]).astype(np.float32)
        if ctx.plane_slope is not None:
            slopes = ctx.plane_slope.take(pixels, axis=1)                 # (2, 2, k): d/dcol, d/drow
        else:
            slopes = plane_slopes(ctx.frame, ctx.inverse, ctx.offset, pixels.ravel()).reshape(2, 2, -1)
        df = f[0] - f[1]
        # (here, last): each plane's miss of the other sample's f
        miss = slopes[0] * dcol + slopes[1] * drow + df
        scale = np.abs(f[1])
        tolerance = np.abs(df) * CONNECT_TOLERANCE + scale * CONNECT_FLOOR + rounding
        # relative to f: no under- or overflow (the march ignores the divisions by a zero f)
        miss /= scale
        tolerance /= scale
        joined = gap[miss[0] * miss[1] <= tolerance * tolerance]
        fronts = b.front1.ravel().take(joined)
        low.ravel()[joined] = np.minimum(low.ravel().take(joined), fronts)
        high.ravel()[joined] = np.maximum(high.ravel().take(joined), fronts)
    # this sample becomes the last: its pixel buffer is swapped in, not copied (the next step
    # writes the other one), and its fronts are a new array every step
    b.front1 = front
    b.pix1, b.pix = b.pix, b.pix1


def continuation_boundary(ctx, border_position, border_normal, outward, view, e, table_base, scale,
                           front, front_v, front_e):
    """The sector where the surface seen at the frame's border, continued flat past the border,
    ends as seen from the receiver: its tangent plane meets the slice plane in a line, and the
    receiver's rays between the border sample and that line's far end hit the plane off screen
    (a wall running up out of the frame, a floor running under its bottom edge).

    The line's direction is n_border x (v x e). Which way along it lies *past* the border is the
    camera's question, not the receiver's: the way that turns the eye's ray to the border sample
    the same way as stepping outward on the screen (`outward`, the half's world step). A border
    surface facing away from the eye, a line along the eye's ray, or a sweep that would pass behind
    the receiver (not one range of sectors) gives no continuation: the front itself is returned."""
    slice_normal = _cross(view[:, None, :], e)                                 # (3, 2N, T)
    line = _cross(border_normal, slice_normal)
    if ctx.frame.orthographic:
        ray = np.broadcast_to(-ctx.ortho_view[:, None, None], line.shape)
    else:
        ray = border_position
    turn = np.einsum("cnt,cnt->nt", _cross(ray, line), _cross(ray, outward))
    facing = np.einsum("cnt,cnt->nt", border_normal, ray) < 0
    sign = np.sign(turn).astype(np.float32)
    line_v = np.einsum("cnt,ct->nt", line, view) * sign
    line_e = np.einsum("cnt,cnt->nt", line, e) * sign
    # the sweep from the border sample to the line's far end is under pi: one range of sectors
    # unless it passes the direction straight away from the camera (behind the receiver)
    sweep = np.abs(np.arctan2(line_e, line_v) - np.arctan2(front_e, front_v))
    usable = facing & (sign != 0) & (sweep < np.pi) & np.isfinite(sweep)
    angle = np.empty(line_v.shape, np.float32)
    usable_e = np.where(usable, line_e, 0.0).astype(np.float32)
    boundary = sector(np.where(usable, line_v, 1.0).astype(np.float32), usable_e, np.abs(usable_e),
                       table_base, scale, angle)
    return np.where(usable, boundary, front)


def _cross(a, b):
    """np.cross(a, b, axis=0) for (3, ...) arrays, the same products and differences without its
    copies to and from a last axis of 3 (a third of the border step's time)."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
