"""The Bitmask march in NumPy (bitmask.py's docstring): each tile's half-slices stepped from near to
far, the sectors each sample covers, the senders it claims, and the layers written from the bits.
compiled_march.py runs the same steps compiled, to the same bits, where numba is there.

The tables and the measure are sectors.py's; what a sender seen from behind sends, hidden_side.py's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scene.environment import OctahedralMap, UniformEnvironment
from .bitmask import BitmaskContext
from .bitmask_senders import add_senders, claim
from .bitmask_surfaces import connect_samples, continuation_boundary
from .sectors import (ANGLE_BINS, BOUNDARY, ENV_GROUPS, GAMMA_BINS, GAMMA_LIMIT, GROUP_ANGLES, MASKS, SECTORS,
                      SLICE_INTEGRAL, STEP_EXPONENT, TINY, popcount, sector)


def light_tile(ctx: BitmaskContext, set_index: int, pixels: np.ndarray, out, slots=None, tile: int = 0) -> None:
    """AO, Direct and Indirect for one tile's pixels by visibility-bitmask slices (with
    ctx.records, Indirect's claims recorded as tile number `tile` instead).

    Both halves of a slice (+d and -d) are marched as rows of one array: they share the slice
    frame (v, e, gamma) and set disjoint bits (h > 0 and h < 0), so their masks are OR-ed at the end.
    """
    slots = pixels if slots is None else slots      # the columns of `out` the tile writes
    receivers = _receivers(ctx, pixels)
    slices = _slice_frames(ctx, receivers)
    march = _half_slices(ctx, receivers, slices)
    occluded, indirect = _march_half_slices(ctx, receivers, march, slots, tile)
    occluded = occluded[:slices.count] | occluded[slices.count:]
    if ctx.open_beyond_border:       # every sector whose far part the frame shows counts as taken
        beyond = _beyond_border(ctx, receivers, march)
        occluded |= np.invert(beyond[:slices.count] | beyond[slices.count:])
    _write_layers(ctx, out, slots, receivers, slices, occluded, indirect)


def _beyond_border(ctx: BitmaskContext, r: _Receivers, m: _HalfSlices) -> np.ndarray:
    """(2N, T) uint32: the sectors of each half-slice whose directions leave the frame.

    Seen from the eye, a direction from the receiver vanishes at one point of the half-slice's
    screen line: at the receiver's own pixel for the direction straight away from the eye, further
    out the nearer the direction turns towards the eye, past the border beyond the view ray through
    the half-slice's last pixel inside the frame. The sectors between that ray and the eye's
    direction v are the ones whose far part no pixel shows: an occluder or sender there is beyond
    the frame (a near one is on screen, and the march has seen it). An orthographic camera's rays
    are parallel: every direction but the one straight away from the eye leaves the frame."""
    scale = np.float32(ANGLE_BINS / 4)
    shape = m.step_col.shape
    angle = np.empty(shape, np.float32)
    if ctx.frame.orthographic:       # each half's far end: the direction straight away from the eye
        far = np.repeat(np.uint8([SECTORS, 0]), shape[0] // 2)[:, None] * np.ones((1, shape[1]), np.uint8)
    else:
        # the ray through the border pixel: (col, row, 1) x w -> p_rel as w grows, the offset vanishing
        col = m.col0 + m.step_col * m.border_reach
        row = m.row0 + m.step_row * m.border_reach
        ray = (ctx.inverse[:, 0, None, None] * col + ctx.inverse[:, 1, None, None] * row
               + ctx.inverse[:, 2, None, None]).astype(np.float32)                 # (3, 2N, T)
        ray_v = np.einsum("cnt,ct->nt", ray, r.view)
        ray_e = np.einsum("cnt,cnt->nt", ray, m.e)
        far = sector(ray_v, ray_e, np.abs(ray_e), m.table_base, scale, angle)
    along_view = np.zeros(shape, np.float32)        # x . e of the direction towards the eye
    eye = sector(np.ones(shape, np.float32), along_view, along_view, m.table_base, scale, angle)
    low, high = np.minimum(eye, far).astype(np.intp), np.maximum(eye, far)
    low *= SECTORS + 1
    low += high
    return MASKS.take(low)


@dataclass(frozen=True, eq=False)
class _Receivers:
    """The tile's pixels as receivers: (T,) image coordinates, (3, T) camera-relative position,
    normal and unit view vector v (towards the eye), and their depth keys (camera units)."""

    cols: np.ndarray
    rows: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    view: np.ndarray
    key: np.ndarray

    @property
    def count(self) -> int:
        return self.cols.size


def _receivers(ctx: BitmaskContext, pixels: np.ndarray) -> _Receivers:
    """Gather the receivers from the padded G-buffer; an orthographic camera has one view vector
    and a key of 1 (its pixel footprint does not shrink with depth)."""
    fc = ctx.frame
    count = pixels.size
    rows, cols = np.divmod(pixels, fc.g.width)
    padded = (rows + 1) * fc.padded_width + cols + 1
    position = fc.g.position_pad.take(padded, axis=1)                 # (3, T) camera-relative
    normal = fc.g.normal_pad.take(padded, axis=1)
    if fc.orthographic:
        view = np.ascontiguousarray(np.broadcast_to(ctx.ortho_view[:, None], (3, count)))
        key = np.ones(count, np.float32)
    else:
        view = -position / np.maximum(np.sqrt(np.einsum("ct,ct->t", position, position)), TINY)
        key = np.einsum("c,ct->t", fc.rows[2, :3], position) + fc.rows[2, 3]
    return _Receivers(cols=cols, rows=rows, position=position, normal=normal, view=view, key=key)


@dataclass(frozen=True, eq=False)
class _SliceFrames:
    """Each receiver's slices, (N, T) per slice: the screen direction d = (d_col, d_row), its world
    move (3, N, T), the unit e in the slice plane perpendicular to v along +d (3, N, T), the
    normal's table row gamma_bin, the slice weight |n_p| x (inner integral) and the step jitter."""

    d_col: np.ndarray
    d_row: np.ndarray
    world_dir: np.ndarray
    e: np.ndarray
    gamma_bin: np.ndarray
    weight: np.ndarray
    jitter: np.ndarray

    @property
    def count(self) -> int:
        return self.d_col.shape[0]


def _slice_frames(ctx: BitmaskContext, r: _Receivers) -> _SliceFrames:
    """The slice plane of each (pixel, slice direction) and the normal's angle gamma in it: the
    sector tables are indexed by gamma, and the slice's weight normalises the estimate (module doc)."""
    # per frame pixel: a context view around the frame shifts the grid, not the pattern
    origin_col, origin_row = (ctx.region[0], ctx.region[1]) if ctx.region else (0, 0)
    angles, jitter = ctx.slices.at(r.cols - origin_col, r.rows - origin_row)   # (N, T) each, per pixel
    d_col, d_row = np.cos(angles), np.sin(angles)
    world_dir = (d_col[None] * ctx.screen_x[:, None, None] + d_row[None] * ctx.screen_y[:, None, None])
    world_dir = world_dir.astype(np.float32)                       # (3, N, T)
    # e: unit vector in the slice plane, perpendicular to v, pointing along +d.
    along = np.einsum("cnt,ct->nt", world_dir, r.view)
    e = world_dir - along[None] * r.view[:, None, :]               # (3, N, T)
    e /= np.maximum(np.sqrt(np.einsum("cnt,cnt->nt", e, e)), TINY)
    n_view = np.einsum("ct,ct->t", r.normal, r.view)              # n . v
    n_e = np.einsum("ct,cnt->nt", r.normal, e)                    # n . e
    gamma = np.clip(np.arctan2(n_e, n_view[None, :]), -GAMMA_LIMIT, GAMMA_LIMIT)
    gamma_bin = np.rint((gamma + GAMMA_LIMIT) * ((GAMMA_BINS - 1) / (2 * GAMMA_LIMIT))).astype(np.intp)
    weight = (np.sqrt(n_e * n_e + n_view[None, :] ** 2) * SLICE_INTEGRAL.take(gamma_bin)).astype(np.float32)
    return _SliceFrames(d_col=d_col, d_row=d_row, world_dir=world_dir, e=e, gamma_bin=gamma_bin, weight=weight,
                        jitter=jitter)


def _radius_in_pixels(ctx: BitmaskContext, key: np.ndarray):
    """(radius in pixels, shortest step) per receiver, (T,) float32 each.

    Steps are at least one pixel long, so that none reads the pixel itself; a radius under a
    pixel cannot be resolved at all: its steps stay on the pixel, which never occludes itself.
    The whole frame (radius 0) is an infinite radius, clamped to the frame's border later."""
    if ctx.radius_scene > 0:
        radius_px = (ctx.radius_scene * ctx.pixels_per_unit / np.maximum(key, TINY)).astype(np.float32)
    else:
        radius_px = np.full(key.size, np.inf, np.float32)
    resolvable = radius_px >= 1
    radius_px *= resolvable
    return radius_px, resolvable.astype(np.float32)


@dataclass(frozen=True, eq=False)
class _HalfSlices:
    """The march of a tile's half-slices, (2N, T) rows: 0..N-1 march +d, N..2N-1 march -d.

    step_col/row: the screen step; col0/row0: the receiver's padded pixel centre; radius_half:
    how far (pixels) the steps spread, reach: how far they may go, border_reach: the last pixel
    inside the frame; table_base: the row of the sector table (gamma); lin_v, lin_e, lin_n:
    x . v, x . e, x . n of a sample as linear functions of its pixel and key (_linear_coefficients);
    outward: the halves' world steps, only when the march continues past the border."""

    e: np.ndarray                    # (3, 2N, T)
    table_base: np.ndarray
    step_col: np.ndarray
    step_row: np.ndarray
    col0: np.ndarray                 # (T,)
    row0: np.ndarray
    reach: np.ndarray
    radius_half: np.ndarray
    border_reach: np.ndarray
    min_step: np.ndarray             # (T,)
    context_start: np.ndarray | None   # with a context view: where its steps start (the frame's edge)
    context_span: np.ndarray | None    # and how far on they spread
    jitter: np.ndarray
    weight: np.ndarray
    lin_v: tuple
    lin_e: tuple
    lin_n: tuple
    outward: np.ndarray | None


def _both(a):
    """a for both halves of each slice: (..., N, T) -> (..., 2N, T)."""
    return np.concatenate([a, a], axis=-2)


def _half_slices(ctx: BitmaskContext, r: _Receivers, s: _SliceFrames) -> _HalfSlices:
    """Everything the march's steps read, set up once per tile.

    How far each half-slice can step before it leaves the padded image (its border pixels are
    background) is its reach: stepping is clamped there instead of clamping every coordinate. The
    radius in pixels is clamped to the reach before the steps are spaced: steps past the image
    would all read its border (background), so a radius wider than the screen would find nothing
    at all instead of the surfaces the screen holds."""
    fc = ctx.frame
    e2 = _both(s.e)
    step_col = np.concatenate([s.d_col, -s.d_col]).astype(np.float32)   # (2N, T): +d, then -d
    step_row = np.concatenate([s.d_row, -s.d_row]).astype(np.float32)
    col0 = (r.cols + 1.5).astype(np.float32)
    row0 = (r.rows + 1.5).astype(np.float32)
    reach = np.minimum(_reach(col0, step_col, float(fc.max_col) + 0.999),
                       _reach(row0, step_row, float(fc.max_row) + 0.999)).astype(np.float32)
    radius_px, min_step = _radius_in_pixels(ctx, r.key)
    radius_half = np.minimum(radius_px[None, :], reach)
    context_start = context_span = None
    if ctx.region is not None:
        # the frame's own steps spread to the frame's edge (its padding ring, as without context),
        # the context's from there to the context's edge
        first_col, first_row, cols, rows = ctx.region
        frame_reach = np.minimum(_reach(col0 - first_col, step_col, cols + 1.999),
                                 _reach(row0 - first_row, step_row, rows + 1.999)).astype(np.float32)
        # a context cell itself (a receiver of the pre-passes, whose light it sends on) spreads its
        # own steps over its whole reach, as a frame without context would: its context steps then
        # re-read the reach's end, and find nothing more
        inside = ((r.cols >= first_col) & (r.cols < first_col + cols)
                  & (r.rows >= first_row) & (r.rows < first_row + rows))[None, :]
        context_start = np.where(inside, np.minimum(radius_px[None, :], frame_reach), radius_half)
        context_span = np.maximum(radius_half - context_start, 0)
        radius_half = context_start
    border_reach = np.minimum(_reach(col0 - 1.001, step_col, float(fc.max_col) - 1.002),
                              _reach(row0 - 1.001, step_row, float(fc.max_row) - 1.002)).astype(np.float32)
    # p . v, p . e, p . n, so that x . axis = s . axis - p . axis needs no per-step subtraction
    p_view = np.einsum("ct,ct->t", r.position, r.view)
    p_e = np.einsum("ct,cnt->nt", r.position, e2)
    p_n = np.einsum("ct,ct->t", r.position, r.normal)
    return _HalfSlices(
        e=e2, table_base=_both((s.gamma_bin * (ANGLE_BINS + 1) + ANGLE_BINS // 2).astype(np.float32) + np.float32(0.5)),
        step_col=step_col, step_row=step_row, col0=col0, row0=row0, reach=reach,
        radius_half=radius_half, border_reach=border_reach, min_step=min_step,
        context_start=context_start, context_span=context_span,
        jitter=_both(s.jitter.astype(np.float32)), weight=_both(s.weight),
        lin_v=_linear_coefficients(ctx, r.view, p_view), lin_e=_linear_coefficients(ctx, e2, p_e),
        lin_n=_linear_coefficients(ctx, r.normal, p_n),
        # reaching the whole frame, the surface seen at the border continues past it: continuation_boundary
        outward=np.concatenate([s.world_dir, -s.world_dir], axis=1) if ctx.continue_past_border else None)


class _StepBuffers:
    """Scratch arrays for one step of the march, (2N, T) each, reused by every step; and the last
    step's sample (its pixel and front), which connect_samples carries into the next."""

    def __init__(self, shape):
        for name in ("distance", "fraction", "col", "row", "xv", "xe", "xn", "tmp", "angle", "xe_abs", "xv_back"):
            setattr(self, name, np.empty(shape, np.float32))
        self.pix = np.empty(shape, np.intp)
        self.pix_col = np.empty(shape, np.intp)
        # the last sample (connect_samples): its front's sector and its pixel (before the first: padding,
        # which is background)
        self.front1 = np.zeros(shape, BOUNDARY.dtype)
        self.pix1 = np.zeros(shape, np.intp)
        self.above = np.empty(shape, bool)


def _march_half_slices(ctx: BitmaskContext, r: _Receivers, m: _HalfSlices, slots=None, tile: int = 0):
    """March every half-slice from near to far, claiming sectors: (occluded bits (2N, T) uint32,
    gathered Indirect (3, T) or None). A sector's sender is the nearest sample that covers it.
    With ctx.records, the claims are recorded (receiver: its column `slots` in the output).

    With the continuation past the border, one more step after the last reads the last pixel
    inside the frame and continues its surface flat past the border."""
    shape = m.step_col.shape
    buffers = _StepBuffers(shape)
    occluded = np.zeros(shape, np.uint32)
    indirect = np.zeros((3, r.count), np.float32) if ctx.frame.do_indirect and ctx.records is None else None
    claims = [] if ctx.records is not None else None
    position_rows = np.ascontiguousarray(r.position.T)                # (T, 3) for the senders' plane test
    infinite_back = None
    if ctx.thickness_scene <= 0:   # the back of every sample is the end of its half of the slice
        n_slices = shape[0] // 2
        infinite_back = np.repeat(np.uint8([SECTORS, 0]), n_slices)[:, None] * np.ones((1, r.count), np.uint8)
    first = 0
    if ctx.compiled:                 # the same steps compiled (compiled_march.py): the same bits
        from . import compiled_march

        compiled_claims = compiled_march.march(ctx, r, m, occluded, indirect)
        if compiled_claims is not None and compiled_claims[0].size:
            claims.append(compiled_claims)
        first = ctx.steps + ctx.context_steps
    for step in range(first, ctx.steps + ctx.context_steps + ctx.continue_past_border):
        border = step == ctx.steps + ctx.context_steps
        _step_distance(ctx, m, step, border, buffers)
        pix, key_s = _gather_sample(ctx, m, buffers)
        bits = _covered_sectors(ctx, r, m, buffers, pix, key_s, border, infinite_back)
        new = np.bitwise_and(bits, np.invert(occluded), out=bits)    # sectors no nearer sample had
        occluded |= new
        if indirect is not None:
            add_senders(ctx, indirect, new, pix, position_rows, m.weight, r.count)
        elif claims is not None:
            claim(claims, new, pix, m.weight, r.count)
    if claims:
        ctx.records.store(tile, *(np.concatenate(part) for part in zip(*claims)), slots)
    return occluded, indirect


def _step_distance(ctx: BitmaskContext, m: _HalfSlices, step: int, border: bool, b: _StepBuffers) -> None:
    """b.distance: how far (pixels) step `step` lies along each half-slice. Step t covers
    ((t + u) / steps) ** STEP_EXPONENT of the radius, u the slice's jitter, at least one pixel and
    no further than the reach; the border step reads the last pixel inside the frame."""
    if border:
        np.copyto(b.distance, m.border_reach)
        return
    if step >= ctx.steps:            # into the context view: from the frame's edge to the context's
        np.add(m.jitter, np.float32(step - ctx.steps), out=b.fraction)
        b.fraction *= np.float32(1.0 / ctx.context_steps)
        np.multiply(b.fraction, m.context_span, out=b.distance)
        b.distance += m.context_start
        np.maximum(b.distance, m.min_step, out=b.distance)
        np.minimum(b.distance, m.reach, out=b.distance)
        return
    np.add(m.jitter, np.float32(step), out=b.fraction)
    b.fraction *= np.float32(1.0 / ctx.steps)
    if STEP_EXPONENT != 1.0:
        np.power(b.fraction, np.float32(STEP_EXPONENT), out=b.fraction)
    np.maximum(np.multiply(b.fraction, m.radius_half, out=b.distance), m.min_step, out=b.distance)
    np.minimum(b.distance, m.reach, out=b.distance)


def _gather_sample(ctx: BitmaskContext, m: _HalfSlices, b: _StepBuffers):
    """(padded pixel index, depth key) of each step's sample, with b.xv, b.xe, b.xn set to its
    x . v, x . e, x . n (x = sample - receiver, scene units).

    x . axis for x = s - p, s rebuilt from (pixel centre, key): linear in the centre's (col, row),
    times the key for a perspective camera, plus the key for an orthographic one."""
    np.multiply(m.step_col, b.distance, out=b.col)
    b.col += m.col0
    np.multiply(m.step_row, b.distance, out=b.row)
    b.row += m.row0
    colf = np.floor(b.col, out=b.col)
    rowf = np.floor(b.row, out=b.row)
    # The gathered pixel's index in integers: a float32 index is exact only below 2^24
    # padded pixels (an 8K frame has more).
    np.copyto(b.pix, rowf, casting="unsafe")
    b.pix *= ctx.frame.padded_width
    np.copyto(b.pix_col, colf, casting="unsafe")
    b.pix += b.pix_col
    key_s = ctx.key.take(b.pix)
    for target, (l0, l1, l2, const) in ((b.xv, m.lin_v), (b.xe, m.lin_e), (b.xn, m.lin_n)):
        np.multiply(colf, l0, out=target)
        target += np.multiply(rowf, l1, out=b.tmp)
        target += l2
        if ctx.frame.orthographic:
            target += np.multiply(key_s, const[1], out=b.tmp)
        else:
            target *= key_s
        target -= const[0]
    return b.pix, key_s


def _covered_sectors(ctx: BitmaskContext, r: _Receivers, m: _HalfSlices, b: _StepBuffers, pix, key_s,
                     border: bool, infinite_back):
    """The sectors (uint32 bits, (2N, T)) each sample covers: from its front (the surface point)
    to its back (the same point `thickness_scene` further from the camera, the end of the
    half-slice when infinitely thick, or the border surface's continuation).

    Nothing at or below the tangent plane occludes (the slice coordinates drop the part of the
    sample off the slice plane, which could lift a coplanar neighbour above it; the tolerance
    covers float32 rounding in the rebuilt position, relative to its depth)."""
    fc = ctx.frame
    scale = np.float32(ANGLE_BINS / 4)
    abs_xe = np.abs(b.xe, out=b.xe_abs)          # front and back share it
    front = sector(b.xv, b.xe, abs_xe, m.table_base, scale, b.angle)
    if border:
        back = continuation_boundary(ctx, fc.g.position_pad.take(pix, axis=1), fc.g.normal_pad.take(pix, axis=1),
                                      m.outward, r.view, m.e, m.table_base, scale, front, b.xv, b.xe)
    elif infinite_back is not None:
        back = infinite_back
    else:
        np.subtract(b.xv, np.float32(ctx.thickness_scene), out=b.xv_back)
        back = sector(b.xv_back, b.xe, abs_xe, m.table_base, scale, b.angle)
    # The plane test cannot be finer than the input positions themselves (float32 far from the
    # origin, half floats passed in as such): their rounding, in scene units, is a floor under it.
    np.multiply(key_s, ctx.plane_tolerance_camera, out=b.tmp)
    b.tmp += np.float32(fc.g.plane_floor)
    above = np.greater(b.xn, b.tmp, out=b.above)
    low, high = np.minimum(front, back), np.maximum(front, back)
    if ctx.connect and not border:
        connect_samples(ctx, b, pix, key_s, front, low, high, above)
    lo = low.astype(np.intp)
    lo *= SECTORS + 1
    lo += high
    bits = MASKS.take(lo)
    bits *= above
    return bits


def _write_layers(ctx: BitmaskContext, out, slots, r: _Receivers, s: _SliceFrames, occluded, indirect) -> None:
    """Weighted sums and their weight (see kernel.RawLayers): the layers are sums / weight, divided
    after the denoiser's blur. AO and a uniform world count the unset bits; a world map is looked
    up per group of sectors (_map_direct); Bounce scales the gathered light."""
    out.weight[0, slots] = s.weight.sum(axis=0)
    visible = (np.float32(SECTORS) - popcount(occluded)) * s.weight
    ao_sum = visible.sum(axis=0) * np.float32(1.0 / SECTORS)
    out.ao[0, slots] = ao_sum
    env = ctx.frame.environment
    if isinstance(env, OctahedralMap):
        out.direct[:, slots] = _map_direct(env, occluded, s.gamma_bin, r.view, s.e, s.weight)
    elif isinstance(env, UniformEnvironment) and not env.is_black:
        out.direct[:, slots] = env.color[:, None] * ao_sum[None, :]
    if indirect is not None:
        indirect *= np.float32(ctx.bounce / SECTORS)
        out.indirect[:, slots] = indirect


def _reach(start, direction, limit):
    """Largest t >= 0 with 0 <= start + t direction <= limit (inf along a zero direction)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(direction > 0, (limit - start) / direction, np.where(direction < 0, -start / direction, np.inf))
    return np.maximum(t, 0)


def _linear_coefficients(ctx, axis, p_axis):
    """(l0, l1, l2, (const, key factor)) with x . axis = (l0 col + l1 row + l2) key - const
    (perspective) or l0 col + l1 row + l2 + key factor x key - const (orthographic), where
    (col, row) is the floor of the padded pixel coordinate.

    p_rel = inverse @ (q - m) with q = (c w, r w, w) (or (c, r, depth) for an orthographic
    camera) and c = col + 0.5 at the centre of padded pixel col (the rows include the padding)."""
    inverse = ctx.inverse.astype(np.float32)
    coeff = np.einsum("ci,c...->i...", inverse, axis)                      # inverse^T axis: (3, ...)
    offset_dot = np.einsum("c,c...->...", ctx.offset.astype(np.float32), axis)
    l0, l1, l2 = coeff[0], coeff[1], coeff[2]
    if ctx.frame.orthographic:
        base = 0.5 * (l0 + l1)
        return l0, l1, base, (p_axis + offset_dot, l2)
    return l0, l1, l2 + 0.5 * (l0 + l1), (p_axis + offset_dot, None)


def _map_direct(env, occluded, gamma_bin, view, e, slice_weight):
    """sum over slices and sector groups of L_in(group centre) x visible fraction x slice weight
    (a weighted sum, like the other layers: divided by the weight later)."""
    per_group = SECTORS // ENV_GROUPS
    total = np.zeros((3, occluded.shape[1]), np.float32)
    group_mask = np.uint32((1 << per_group) - 1)
    for group in range(ENV_GROUPS):
        h = GROUP_ANGLES[:, group].take(gamma_bin)                 # (N, T)
        direction = np.cos(h)[None] * view[:, None, :] + np.sin(h)[None] * e   # (3, N, T)
        radiance = env.lookup(*(d.ravel() for d in direction)).reshape(3, *h.shape)
        hidden = popcount((occluded >> np.uint32(group * per_group)) & group_mask)
        visible = (np.float32(per_group) - hidden) * slice_weight * np.float32(1.0 / SECTORS)
        total += np.einsum("cnt,nt->ct", radiance, visible)
    return total
