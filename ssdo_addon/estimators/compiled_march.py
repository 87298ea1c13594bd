"""The Bitmask march's steps compiled to native code with numba, where numba is installed.

NumPy spends about 80 whole-array operations on every step of every half-slice (bitmask.py), each
a pass over memory; compiled, a step is a few short loops over a tile's row, in cache. The NumPy
steps stay the reference: this loop does the same float32 operations in the same order (step,
then half-slice row, then pixel, as the arrays are laid out), with numpy's NaN rules for min and
max and its clipped table indices, and gives the same bits (tests/test_compiled_march.py compares
the two on every configuration the march has). It uses only operations IEEE 754 rounds exactly
(add, multiply, divide, square root, floor, comparisons): numpy's transcendental functions may be
SIMD approximations that differ from libm from one CPU to another, which is one reason the border
step (its arctan2) stays in NumPy. So do the few-receiver marches (thin surfaces) that read planes
or senders per hit: both are a small share of the work.

numba is optional (`pip install "ssdo-addon[fast]"`): without it, or with SSDO_COMPILED=0 in the
environment, the NumPy steps run. Setting numba up takes a process about 0.7 s, so this module is
imported only for a march that repays it or where the caller set it up ahead
(compiled_steps.load_compiled_steps_early); the march is compiled once per machine (numba's cache, beside
this file where that is writable, else in the user's cache directory) and loaded before the
tiles start."""

from __future__ import annotations

import contextlib

import numpy as np

from . import sectors

numba_failure = None
try:                                 # an optional dependency: the NumPy steps are the reference
    import numba
except ImportError:                  # not installed
    numba = None
except Exception as error:           # installed and broken: llvmlite's library not loading (OSError), ...
    numba, numba_failure = None, f"{type(error).__name__}: {error}"


if numba is not None:
    _jit = numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
    # the helpers are inlined where they are called: one cached function to load, not seven
    _inline = numba.njit(inline="always", fastmath=False, error_model="numpy")
    _F0, _F1 = np.float32(0.0), np.float32(1.0)

    @_inline
    def _max(a, b):
        """np.maximum: NaN if either is NaN."""
        if a != a:
            return a
        if b != b:
            return b
        return a if a >= b else b

    @_inline
    def _min(a, b):
        """np.minimum: NaN if either is NaN."""
        if a != a:
            return a
        if b != b:
            return b
        return a if a <= b else b

    @_inline
    def _table_position(xv, xe, abs_xe, base, scale):
        """sectors.sector's table position (before the index): the pseudo-angle, scaled, on the
        gamma row's base."""
        out = np.abs(xv) + abs_xe
        out = xv / out
        out = _F1 - out
        out = np.copysign(out, xe)
        out = out * scale
        return out + base

    @_inline
    def _table_index(position, last):
        """numpy's intp cast and take(mode="clip") of a table position: NaN casts to the most
        negative integer, clipped to 0."""
        index = np.int32(position) if position == position else np.int32(0)
        return min(max(index, np.int32(0)), last)

    @_inline
    def _popcount(bits, popcount16):
        return np.float32(popcount16[bits & np.uint32(0xFFFF)]) + np.float32(popcount16[bits >> np.uint32(16)])

    @_inline
    def _hidden_factor(fit, normal0, normal1, normal2, receiver, position_pad, sender):
        """bitmask.hidden_side_factor for one sender seen from behind."""
        t0 = receiver[0] - position_pad[0, sender]
        t1 = receiver[1] - position_pad[1, sender]
        t2 = receiver[2] - position_pad[2, sender]
        length = t0 * t0
        length = length + t1 * t1
        length = length + t2 * t2
        norm = _max(np.sqrt(length), np.float32(1e-30))
        t0, t1, t2 = t0 / norm, t1 / norm, t2 / norm
        seen = fit[0] + ((normal0 * fit[1] + normal1 * fit[2]) + normal2 * fit[3])
        hidden = fit[0] + ((t0 * fit[1] + t1 * fit[2]) + t2 * fit[3])
        return _min(_max(hidden / _max(seen, np.float32(1e-30)), _F0), _F1)

    @_jit
    def _march(steps, context_steps, jitter, radius_half, min_step, reach, context_start, context_span,
               step_col, step_row, col0, row0, padded_width, key,
               lin_v, lin_e, lin_n, orthographic, table_base, thickness, infinite_back,
               plane_tolerance, plane_floor, connect, plane_slope, rounding_base,
               connect_tolerance, connect_floor, slice_weight, occluded, boundary, masks, popcount16,
               sectors, scale, record, senders, position_rows, fit, position_pad, indirect):
        """Steps 0 .. steps + context_steps - 1 of bitmask_march._march_half_slices, in its order.
        lin_v, lin_n: (5, T) and lin_e (5, 2N, T): l0, l1, l2, const, key factor. Returns the
        claims (receiver column, sender pixel, weight) in NumPy's order when `record`; adds to
        `indirect` (3, T) when it has columns.

        Each step of each half-slice row is a few short loops over the row's pixels: the
        arithmetic in loops without branches or gathers, which the compiler turns into vector
        instructions, and the table lookups and claims in their own. As one long loop the same
        work took 26 ns per pixel-step, NumPy's speed: scalar code, one chain of dependent loads
        and divisions per pixel; split, about a quarter of that."""
        lanes, count = step_col.shape
        halves = lanes // 2
        inverse_steps = np.float32(1.0 / steps)
        inverse_context = np.float32(1.0 / max(context_steps, 1))
        width = np.int32(padded_width)
        last_boundary = np.int32(boundary.size - 1)
        front1 = np.zeros((lanes, count), np.uint8)
        pix1 = np.zeros((lanes, count), np.int32)
        colf = np.empty(count, np.float32)
        rowf = np.empty(count, np.float32)
        pix = np.empty(count, np.int32)
        key_s = np.empty(count, np.float32)
        at_front = np.empty(count, np.float32)
        at_back = np.empty(count, np.float32)
        above = np.empty(count, np.bool_)
        low = np.empty(count, np.uint8)
        high = np.empty(count, np.uint8)
        front = np.empty(count, np.uint8)
        gather = indirect.shape[1] > 0
        step_sum = np.zeros((3, count), np.float64)
        capacity = max(1024, lanes * count * 2) if record else 1
        claim_receiver = np.empty(capacity, np.int64)
        claim_sender = np.empty(capacity, np.int64)
        claim_weight = np.empty(capacity, np.float32)
        claimed = 0
        for step in range(steps + context_steps):
            hit_this_step = False
            if gather:
                step_sum[:] = 0.0
            context = step >= steps
            offset = np.float32(step - steps) if context else np.float32(step)
            inverse = inverse_context if context else inverse_steps
            for n in range(lanes):
                # the sample's pixel (bitmask_march._step_distance, _gather_sample)
                if context:
                    for t in range(count):
                        distance = (jitter[n, t] + offset) * inverse
                        distance = distance * context_span[n, t]
                        distance = distance + context_start[n, t]
                        distance = _min(_max(distance, min_step[t]), reach[n, t])
                        colf[t] = np.floor(step_col[n, t] * distance + col0[t])
                        rowf[t] = np.floor(step_row[n, t] * distance + row0[t])
                else:
                    for t in range(count):
                        distance = (jitter[n, t] + offset) * inverse
                        distance = distance * radius_half[n, t]
                        distance = _min(_max(distance, min_step[t]), reach[n, t])
                        colf[t] = np.floor(step_col[n, t] * distance + col0[t])
                        rowf[t] = np.floor(step_row[n, t] * distance + row0[t])
                for t in range(count):
                    pix[t] = np.int32(rowf[t]) * width + np.int32(colf[t])
                for t in range(count):
                    key_s[t] = key[pix[t]]
                # its slice coordinates, sector table positions and plane test (_covered_sectors)
                for t in range(count):
                    c, r, k = colf[t], rowf[t], key_s[t]
                    xv = c * lin_v[0, t] + r * lin_v[1, t]
                    xv = xv + lin_v[2, t]
                    xe = c * lin_e[0, n, t] + r * lin_e[1, n, t]
                    xe = xe + lin_e[2, n, t]
                    xn = c * lin_n[0, t] + r * lin_n[1, t]
                    xn = xn + lin_n[2, t]
                    if orthographic:
                        xv = xv + k * lin_v[4, t]
                        xe = xe + k * lin_e[4, n, t]
                        xn = xn + k * lin_n[4, t]
                    else:
                        xv = xv * k
                        xe = xe * k
                        xn = xn * k
                    xv = xv - lin_v[3, t]
                    xe = xe - lin_e[3, n, t]
                    xn = xn - lin_n[3, t]
                    abs_xe = np.abs(xe)
                    at_front[t] = _table_position(xv, xe, abs_xe, table_base[n, t], scale)
                    at_back[t] = _table_position(xv - thickness, xe, abs_xe, table_base[n, t], scale)
                    above[t] = xn > k * plane_tolerance + plane_floor
                for t in range(count):
                    f = boundary[_table_index(at_front[t], last_boundary)]
                    if infinite_back:
                        b = np.uint8(sectors) if n < halves else np.uint8(0)
                    else:
                        b = boundary[_table_index(at_back[t], last_boundary)]
                    front[t] = f
                    low[t] = min(f, b)
                    high[t] = max(f, b)
                if connect:                     # connect_samples
                    for t in range(count):
                        last_front = front1[n, t]
                        if (last_front < low[t] or last_front > high[t]) and above[t]:
                            p = np.int64(pix[t])
                            last = np.int64(pix1[n, t])
                            f0 = key_s[t]
                            f1 = key[last]
                            rounding = rounding_base
                            if not orthographic:
                                f0 = _F1 / f0
                                f1 = _F1 / f1
                                rounding = rounding * f1 * f1
                            dcol = np.float32((last % padded_width) - (p % padded_width))
                            drow = np.float32((last // padded_width) - (p // padded_width))
                            df = f0 - f1
                            miss0 = plane_slope[0, p] * dcol + plane_slope[1, p] * drow
                            miss0 = miss0 + df
                            miss1 = plane_slope[0, last] * dcol + plane_slope[1, last] * drow
                            miss1 = miss1 + df
                            span = np.abs(f1)
                            tolerance = np.abs(df) * connect_tolerance + span * connect_floor
                            tolerance = tolerance + rounding
                            miss0 = miss0 / span
                            miss1 = miss1 / span
                            tolerance = tolerance / span
                            if miss0 * miss1 <= tolerance * tolerance:
                                low[t] = min(low[t], last_front)
                                high[t] = max(high[t], last_front)
                    for t in range(count):
                        front1[n, t] = front[t]
                        pix1[n, t] = pix[t]
                # the sectors no nearer sample had, and what claimed them
                for t in range(count):
                    bits = masks[np.int32(low[t]) * np.int32(sectors + 1) + np.int32(high[t])] * np.uint32(above[t])
                    before = occluded[n, t]
                    new = bits & ~before
                    occluded[n, t] = before | new
                    if new == 0:
                        continue
                    weight = _popcount(new, popcount16) * slice_weight[n, t]
                    p = np.int64(pix[t])
                    if record:
                        if claimed == capacity:
                            capacity *= 2
                            claim_receiver = _grown(claim_receiver, capacity)
                            claim_sender = _grown(claim_sender, capacity)
                            claim_weight = _grown(claim_weight, capacity)
                        claim_receiver[claimed] = t
                        claim_sender[claimed] = p
                        claim_weight[claimed] = weight
                        claimed += 1
                    elif gather:
                        hit_this_step = True
                        sent0, sent1, sent2 = senders[p, 4], senders[p, 5], senders[p, 6]
                        plane = senders[p, 0] * position_rows[t, 0] + senders[p, 1] * position_rows[t, 1]
                        plane = plane + senders[p, 2] * position_rows[t, 2]
                        if not plane > senders[p, 3]:
                            factor = _hidden_factor(fit, senders[p, 0], senders[p, 1], senders[p, 2],
                                                    position_rows[t], position_pad, p)
                            sent0, sent1, sent2 = sent0 * factor, sent1 * factor, sent2 * factor
                        step_sum[0, t] += np.float64(sent0 * weight)
                        step_sum[1, t] += np.float64(sent1 * weight)
                        step_sum[2, t] += np.float64(sent2 * weight)
            if hit_this_step:            # NumPy adds each step's sums over the tile's hits as float32
                for c in range(3):
                    for t in range(count):
                        indirect[c, t] += np.float32(step_sum[c, t])
        return claim_receiver[:claimed], claim_sender[:claimed], claim_weight[:claimed]

    @_inline
    def _grown(array, capacity):
        grown = np.empty(capacity, array.dtype)
        grown[:array.size] = array
        return grown


# _march's arguments in order, each with its type: a dtype and a number of dimensions for arrays,
# or a scalar type. Every call passes them through _arguments, so that there is one signature to
# compile (and to cache, and to set up ahead: set_up) whatever the configuration.
_ARGUMENTS = (
    ("steps", np.int64), ("context_steps", np.int64), ("jitter", (np.float32, 2)),
    ("radius_half", (np.float32, 2)), ("min_step", (np.float32, 1)), ("reach", (np.float32, 2)),
    ("context_start", (np.float32, 2)), ("context_span", (np.float32, 2)), ("step_col", (np.float32, 2)),
    ("step_row", (np.float32, 2)), ("col0", (np.float32, 1)), ("row0", (np.float32, 1)),
    ("padded_width", np.int64), ("key", (np.float32, 1)), ("lin_v", (np.float32, 2)),
    ("lin_e", (np.float32, 3)), ("lin_n", (np.float32, 2)), ("orthographic", bool),
    ("table_base", (np.float32, 2)), ("thickness", np.float32), ("infinite_back", bool),
    ("plane_tolerance", np.float32), ("plane_floor", np.float32), ("connect", bool),
    ("plane_slope", (np.float32, 2)), ("rounding_base", np.float32), ("connect_tolerance", np.float32),
    ("connect_floor", np.float32), ("slice_weight", (np.float32, 2)), ("occluded", (np.uint32, 2)),
    ("boundary", (np.uint8, 1)), ("masks", (np.uint32, 1)), ("popcount16", (np.uint8, 1)),
    ("sectors", np.int64), ("scale", np.float32), ("record", bool), ("senders", (np.float32, 2)),
    ("position_rows", (np.float32, 2)), ("fit", (np.float32, 1)), ("position_pad", (np.float32, 2)),
    ("indirect", (np.float32, 2)),
)
_WRITTEN = ("occluded", "indirect")      # written in place: passed as they are, never copied


def _arguments(values: dict) -> tuple:
    """values in _march's order and types: arrays C-contiguous and writeable (a read-only
    broadcast is copied), scalars as numpy scalars."""
    ordered = []
    for name, kind in _ARGUMENTS:
        value = values[name]
        if isinstance(kind, tuple):
            dtype, dimensions = kind
            array = np.asarray(value)
            if name in _WRITTEN:
                assert array.dtype == dtype and array.flags.c_contiguous and array.flags.writeable, name
            elif not (array.dtype == dtype and array.flags.c_contiguous and array.flags.writeable):
                array = np.array(array, dtype, order="C")
            assert array.ndim == dimensions, name
            ordered.append(array)
        else:
            ordered.append(kind(value))
    return tuple(ordered)


def march(ctx, r, m, occluded, indirect):
    """Run the ordinary and context steps of bitmask_march._march_half_slices compiled; returns the claims
    (receiver column, sender pixel, weight) when ctx.records, else None. indirect: (3, T) or None."""
    fc = ctx.frame
    shape = m.step_col.shape
    count = shape[1]
    lanes = lambda a: np.broadcast_to(a, shape)

    def linear(coefficients, target_shape):
        l0, l1, l2, (const, key_factor) = coefficients
        parts = [l0, l1, l2, const, key_factor if key_factor is not None else np.zeros(target_shape, np.float32)]
        return np.stack([np.broadcast_to(p, target_shape) for p in parts])

    nothing = np.zeros((1, 1), np.float32)
    context = m.context_start is not None
    record = ctx.records is not None
    gather = indirect is not None
    with _interrupts_kept():
        claims = _march(*_arguments(dict(
            steps=ctx.steps, context_steps=ctx.context_steps, jitter=lanes(m.jitter), radius_half=lanes(m.radius_half),
            min_step=m.min_step, reach=lanes(m.reach),
            context_start=lanes(m.context_start) if context else nothing,
            context_span=lanes(m.context_span) if context else nothing,
            step_col=m.step_col, step_row=m.step_row, col0=m.col0, row0=m.row0, padded_width=fc.padded_width,
            key=ctx.key, lin_v=linear(m.lin_v, (count,)), lin_e=linear(m.lin_e, shape),
            lin_n=linear(m.lin_n, (count,)), orthographic=fc.orthographic, table_base=m.table_base,
            thickness=ctx.thickness_scene, infinite_back=ctx.thickness_scene <= 0,
            plane_tolerance=ctx.plane_tolerance_camera, plane_floor=fc.g.plane_floor, connect=ctx.connect,
            plane_slope=ctx.plane_slope if ctx.connect else nothing,
            rounding_base=np.float32(fc.g.plane_floor * fc.camera_scale),
            connect_tolerance=sectors.CONNECT_TOLERANCE, connect_floor=sectors.CONNECT_FLOOR,
            slice_weight=lanes(m.weight), occluded=occluded, boundary=sectors.BOUNDARY, masks=sectors.MASKS,
            popcount16=sectors.POPCOUNT16, sectors=sectors.SECTORS, scale=np.float32(sectors.ANGLE_BINS / 4),
            record=record, senders=ctx.senders if gather else np.zeros((1, 8), np.float32),
            position_rows=r.position.T if gather else np.zeros((1, 3), np.float32),
            fit=ctx.lighting_fit if gather else np.zeros(4, np.float32),
            position_pad=fc.g.position_pad if gather else nothing,
            indirect=indirect if gather else np.zeros((3, 0), np.float32))))
    return claims if record else None


@contextlib.contextmanager
def _interrupts_kept():
    """A Ctrl-C (or the CLI's SIGTERM) that lands in numba's own Python code during a call (its
    lazy unpickling of constants) comes out as a SystemError caused by the KeyboardInterrupt: raise
    the interrupt itself, which the callers handle (one line, exit code 130)."""
    try:
        yield
    except SystemError as error:
        cause = error
        while cause is not None and not isinstance(cause, KeyboardInterrupt):
            cause = cause.__cause__ or cause.__context__
        if cause is not None:
            raise KeyboardInterrupt from None
        raise


def set_up() -> None:
    """Compile the march, or load it from numba's cache, with numba's compiler set up on the way
    (its imports and registries: most of a first call's time), by a call that marches nothing."""
    if numba is None:
        return
    values = {}
    for name, kind in _ARGUMENTS:
        if isinstance(kind, tuple):
            values[name] = np.zeros((1,) * kind[1], kind[0])
        else:
            values[name] = 0
    with _interrupts_kept():
        _march(*_arguments(values))


def usable(ctx) -> bool:
    """The contexts this loop reproduces: the NumPy steps' other branches (a step exponent, other
    hidden sides, senders or planes read per hit for a few receivers) stay in NumPy."""
    if numba is None or sectors.STEP_EXPONENT != 1.0:
        return False
    if ctx.key.size >= 1 << 31:      # the loops index pixels in int32 (a frame of 46K x 46K)
        return False
    if ctx.connect and ctx.plane_slope is None:
        return False
    gathers = ctx.frame.do_indirect and ctx.records is None
    return not gathers or (ctx.senders is not None and ctx.hidden_side == "fitted"
                           and ctx.lighting_fit is not None)


