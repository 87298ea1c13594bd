"""More diffuse bounces from one march: the transport it found, recorded and applied again.

A Bitmask march finds, for every receiver, the sender of each sector it claims and the weight of
that claim (bits x slice weight, bitmask._claim). The light gathered is linear in what the senders
send, so the claims are the frame's transport operator M: Indirect = M (what the senders send).
Kept, they give every further bounce as one more product, bounce k + 1 = M (albedo x bounce k),
and in screen-space world mode the world light the senders pass on, M (albedo x Direct), from the
same march. A march per bounce (the pre-passes Classic and Marched still run) cost 0.3-0.6 of the
whole trace each, at a quarter of the steps; a product costs a few sparse sums over the claims.

Records are written by each tile into its own stretch of arrays sized for the most claims a tile
can make (32 sectors per slice per receiver), in memory the fork shares. Pages never written
are never allocated, so what is used is what was claimed. They are read back in tile order,
whatever process marched each tile, so the sums are the same for any worker count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .parallel import shared_array

# Claims are turned into weights in chunks of this many, so that the (3, K) gathers stay small.
_CHUNK = 1 << 20


class SenderRecords:
    """Where a march's tiles record their claims: tile i writes at most `capacity[i]` of them from
    `start[i]` on, and how many it wrote in counts[i]."""

    def __init__(self, tile_sizes, claims_per_pixel: int, shared: bool):
        capacity = np.asarray(tile_sizes, np.int64) * claims_per_pixel
        self.start = np.concatenate([[0], np.cumsum(capacity)[:-1]]).astype(np.int64)
        self.capacity = capacity
        total = int(capacity.sum())
        make = shared_array if shared else (lambda shape, dtype: np.zeros(shape, dtype))
        self.receiver = make((total,), np.int32)
        self.sender = make((total,), np.int32)
        self.weight = make((total,), np.float32)
        self.counts = make((len(capacity),), np.int64)

    def store(self, tile: int, local_receiver, sender, weight, columns) -> None:
        """One tile's claims: local_receiver indexes `columns`, the receivers' output columns."""
        count = local_receiver.size
        if count > self.capacity[tile]:
            raise AssertionError(f"tile {tile} claimed {count} sectors, more than its {self.capacity[tile]}")
        at = slice(int(self.start[tile]), int(self.start[tile]) + count)
        self.receiver[at] = np.asarray(columns).take(local_receiver)
        self.sender[at] = sender
        self.weight[at] = weight
        self.counts[tile] = count

    def collected(self) -> "Transport":
        """Every tile's claims, in tile order (the same for any worker count)."""
        parts = [slice(int(start), int(start + count)) for start, count in zip(self.start, self.counts) if count]
        gather = lambda a: np.concatenate([a[part] for part in parts]) if parts else a[:0].copy()
        return Transport(receiver=gather(self.receiver), sender=gather(self.sender), weight=gather(self.weight))


@dataclass(eq=False)
class Transport:
    """A march's claims: the receiver's output column, the sender's padded pixel, bits x slice
    weight (the light of the sender is still to be multiplied in)."""

    receiver: np.ndarray             # (K,) int32
    sender: np.ndarray               # (K,) int32
    weight: np.ndarray               # (K,) float32

    @property
    def size(self) -> int:
        return self.receiver.size

    def with_hidden_sides(self, gbuffer, fit, hidden_side: str) -> np.ndarray:
        """(K,) float32 weights with each sender seen from behind (the receiver behind its tangent
        plane) scaled as bitmask._add_senders does: by hidden_side_factor ("fitted"), 0 ("black")
        or 1 ("visible"). The receivers are the unpadded grid's pixels, in flat order."""
        from .bitmask import hidden_side_factor

        weights = self.weight.copy()
        if hidden_side == "visible":
            return weights
        padded_width = gbuffer.width + 2
        for first in range(0, self.size, _CHUNK):
            part = slice(first, first + _CHUNK)
            row, col = np.divmod(self.receiver[part].astype(np.intp), gbuffer.width)
            receiver = gbuffer.position_pad.take((row + 1) * padded_width + col + 1, axis=1)     # (3, k)
            sender = self.sender[part].astype(np.intp)
            normal = gbuffer.normal_pad.take(sender, axis=1)
            offset = receiver - gbuffer.position_pad.take(sender, axis=1)
            behind = np.flatnonzero(np.einsum("ck,ck->k", normal, offset) <= 0)
            if not behind.size:
                continue
            if hidden_side == "black":
                factor = 0.0
            else:
                factor = hidden_side_factor(fit, gbuffer.position_pad, normal.take(behind, axis=1).T,
                                            receiver.take(behind, axis=1).T, sender.take(behind))
            weights[first + behind] *= factor
        return weights

    def gathered(self, weights, sent_pad, columns: int) -> np.ndarray:
        """(3, columns) float32: sum over each receiver's claims of weight x what the sender sends
        (sent_pad (3, padded pixels)), the raw Indirect before Bounce's scale."""
        out = np.empty((3, columns), np.float32)
        for c in range(3):
            out[c] = np.bincount(self.receiver, weights=weights * sent_pad[c].take(self.sender), minlength=columns)
        return out
