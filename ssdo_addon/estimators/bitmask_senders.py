"""What the Bitmask march's senders send: one row per pixel (normal, plane, radiance) gathered per
hit, the light each adds to its receiver (a sender seen from behind through hidden_side.py), and
the claims recorded for the bounce transport instead of light gathered.
"""

from __future__ import annotations

import numpy as np

from ..base.memory import zeros
from ..base.parallel import shared_array
from .hidden_side import hidden_side_factor
from .sectors import popcount


def sender_rows(g, workers: int) -> np.ndarray:
    """What a sender contributes, one row per padded pixel so that a hit gathers one row:
    [normal, normal . position (its plane), radiance, 0]; shared with forked workers."""
    shape = (g.position_pad.shape[1], 8)
    senders = shared_array(shape) if workers > 1 else zeros(shape)
    return _fill_sender_rows(senders, g.normal_pad, g.position_pad, g.radiance_pad)


def _sender_rows_at(g, pixels: np.ndarray) -> np.ndarray:
    """sender_rows for the padded pixels given alone, (K, 8), the same numbers."""
    return _fill_sender_rows(np.zeros((pixels.size, 8), np.float32), g.normal_pad.take(pixels, axis=1),
                             g.position_pad.take(pixels, axis=1), g.radiance_pad.take(pixels, axis=1))


def _fill_sender_rows(rows, normal, position, radiance) -> np.ndarray:
    rows[:, 0:3] = normal.T
    rows[:, 3] = np.einsum("cp,cp->p", normal, position)
    rows[:, 4:7] = radiance.T
    return rows


def add_senders(ctx, indirect, new, pix, position_rows, slice_weight, count):
    """Light from the samples that claimed sectors: L_sender x new bits x slice weight, where
    L_sender is what a sender facing the receiver (receiver above its plane) sends, and for one
    seen from behind its hidden side's estimate (module doc, hidden_side_factor)."""
    hits = np.flatnonzero(new != 0)                  # on booleans: 2.6x faster than on the bits
    if not hits.size:
        return
    pixel_of = hits % count
    sender_pixels = pix.ravel().take(hits)
    if ctx.senders is None:                                             # few receivers: gather per hit
        rows = _sender_rows_at(ctx.frame.g, sender_pixels)
    else:
        rows = ctx.senders.take(sender_pixels, axis=0)                  # (K, 8)
    receiver = position_rows.take(pixel_of, axis=0)                    # (K, 3)
    facing = np.einsum("ki,ki->k", rows[:, 0:3], receiver) > rows[:, 3]
    sent = rows[:, 4:7]
    if not facing.all() and ctx.hidden_side != "visible":
        behind = np.flatnonzero(~facing)
        if ctx.hidden_side == "black":
            sent[behind] = 0.0
        else:
            sent[behind] *= hidden_side_factor(ctx.lighting_fit, ctx.frame.g.position_pad, rows[behind, 0:3],
                                               receiver[behind], sender_pixels.take(behind))[:, None]
    weight = popcount(new.ravel().take(hits))
    weight *= slice_weight.ravel().take(hits)
    for c in range(3):
        indirect[c] += np.bincount(pixel_of, weights=sent[:, c] * weight, minlength=count).astype(np.float32)


def claim(claims: list, new, pix, slice_weight, count) -> None:
    """Record the samples that claimed sectors this step: (tile column of the receiver, sender's
    padded pixel, bits x slice weight), what add_senders multiplies by the sender's light."""
    hits = np.flatnonzero(new != 0)
    if not hits.size:
        return
    weight = popcount(new.ravel().take(hits))
    weight *= slice_weight.ravel().take(hits)
    claims.append((hits % count, pix.ravel().take(hits), weight))
