"""More diffuse bounces from one march: the transport it found, recorded and applied again.

A Bitmask march finds, for every receiver, the sender of each sector it claims and the weight of
that claim (bits x slice weight, bitmask.claim). The light gathered is linear in what the senders
send, so the claims are the frame's transport operator M: Indirect = M (what the senders send).
Kept, they give every further bounce as one more product, bounce k + 1 = M (albedo x bounce k),
and in screen-space world mode the world light the senders pass on, M (albedo x Direct), from the
same march. A march per bounce (the pre-passes Classic and Marched still run) cost 0.3-0.6 of the
whole trace each, at a quarter of the steps; a product costs a few sparse sums over the claims.

Forked workers write each tile's claims into its own stretch of arrays sized for the most a tile
can make (each claim takes at least one of its half-slice's 32 sectors), in shared memory mapped
without reserving it: only the pages written are committed, under a tenth of the bound. In one
process the tiles' arrays are kept as they come. Either way they are read back in tile order,
whatever process marched each tile, so the sums are the same for any worker count. A frame with
more than settings.claims_limit traced pixels x slices (about 66 bytes each; full resolution at
4K with many slices, the Final preset with its context view above 1440p) lights its bounces with
a march each instead (lighting/compute.py), so the claims stay under about a gigabyte.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from ..base.parallel import BAND_THREADS, run_threaded, shared_array
from .hidden_side import fitted_ratio, towards_receivers

# Claims per part of the products over them (Transport._parts).
PART_CLAIMS = 1 << 16


class SenderRecords:
    """Where a march's tiles record their claims.

    Forked workers (shared): tile i writes at most capacity[i] of them from start[i] on, in shared
    memory mapped without reserving it (only the pages written count), and how many in counts[i].
    In one process: each tile's arrays are kept as they come, no bound needed."""

    def __init__(self, tile_sizes, claims_per_pixel: int, shared: bool):
        self.shared = shared
        self.tiles = {}
        self.owner = os.getpid()     # claims kept in this process's memory must be stored by it
        if not shared:
            return
        capacity = np.asarray(tile_sizes, np.int64) * claims_per_pixel
        self.start = np.concatenate([[0], np.cumsum(capacity)[:-1]]).astype(np.int64)
        self.capacity = capacity
        total = int(capacity.sum())
        self.receiver = shared_array((total,), np.int32, reserve=False)
        self.sender = shared_array((total,), np.int32, reserve=False)
        self.weight = shared_array((total,), np.float32, reserve=False)
        self.counts = shared_array((len(capacity),), np.int64)

    def store(self, tile: int, local_receiver, sender, weight, columns) -> None:
        """One tile's claims, ordered by receiver (a stable sort: each receiver's in march order):
        local_receiver indexes `columns`, the receivers' output columns."""
        order = np.argsort(local_receiver.astype(np.uint16), kind="stable")   # tiles < 2^16 pixels: radix
        receiver = np.asarray(columns).take(local_receiver.take(order)).astype(np.int32)
        if not self.shared:
            if os.getpid() != self.owner:
                raise RuntimeError("claims kept in one process were stored by a forked worker")
            self.tiles[tile] = (receiver, sender.take(order).astype(np.int32), weight.take(order))
            return
        count = receiver.size
        if count > self.capacity[tile]:
            raise AssertionError(f"tile {tile} claimed {count} sectors, more than its {self.capacity[tile]}")
        at = slice(int(self.start[tile]), int(self.start[tile]) + count)
        self.receiver[at] = receiver
        self.sender[at] = sender.take(order)
        self.weight[at] = weight.take(order)
        self.counts[tile] = count

    def collected(self) -> "Transport":
        """Every tile's claims, in tile order (the same for any worker count)."""
        if not self.shared:
            return self._collected_from_tiles()
        spans = [slice(int(start), int(start + count)) for start, count in zip(self.start, self.counts) if count]
        parts = [(self.receiver[at], self.sender[at], self.weight[at]) for at in spans]
        return Transport.joined(Transport(*part) for part in parts)

    def _collected_from_tiles(self) -> "Transport":
        """The kept tiles' claims in tile order, each tile let go once copied (so the peak is
        the claims and one tile, not the claims twice)."""
        total = sum(parts[0].size for parts in self.tiles.values())
        out = Transport(np.empty(total, np.int32), np.empty(total, np.int32), np.empty(total, np.float32))
        at = 0
        for tile in sorted(self.tiles):
            receiver, sender, weight = self.tiles.pop(tile)
            end = at + receiver.size
            out.receiver[at:end], out.sender[at:end], out.weight[at:end] = receiver, sender, weight
            at = end
        return out


@dataclass(eq=False)
class Transport:
    """A march's claims, each receiver's together (its runs): the receiver's output column, the
    sender's padded pixel, bits x slice weight (the light of the sender is still to be multiplied in)."""

    receiver: np.ndarray             # (K,) int32, each receiver's claims contiguous
    sender: np.ndarray               # (K,) int32
    weight: np.ndarray               # (K,) float32
    _runs: tuple | None = field(default=None, init=False, repr=False)      # runs(), found once
    _behind: list | None = field(default=None, init=False, repr=False)     # _seen_from_behind()

    @property
    def size(self) -> int:
        return self.receiver.size

    def runs(self):
        """(first claim of each receiver's run, that receiver's column), for np.add.reduceat."""
        if self._runs is None:
            first = np.flatnonzero(np.diff(self.receiver)) + 1 if self.size else np.zeros(0, np.intp)
            first = np.concatenate([[0], first]) if self.size else first
            self._runs = (first, self.receiver.take(first))
        return self._runs

    @classmethod
    def empty(cls) -> "Transport":
        return cls(np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0, np.float32))

    @classmethod
    def joined(cls, parts) -> "Transport":
        """One transport of several, in order (each receiver's claims in one part)."""
        parts = list(parts)
        if not parts:
            return cls.empty()
        return cls(*(np.concatenate(column) for column in zip(*((p.receiver, p.sender, p.weight) for p in parts))))

    def with_hidden_sides(self, gbuffer, fit, hidden_side: str) -> np.ndarray:
        """(K,) float32 weights with each sender seen from behind (the receiver behind its tangent
        plane) scaled as bitmask.add_senders does: by hidden_side_factor ("fitted"), 0 ("black")
        or 1 ("visible"). The receivers are the unpadded grid's pixels, in flat order."""

        weights = self.weight.copy()
        if hidden_side == "visible" or not self.size:
            return weights
        parts = self._seen_from_behind(gbuffer)

        def scale(part):
            behind, normal, towards = part
            weights[behind] *= np.float32(0) if hidden_side == "black" else fitted_ratio(fit, normal, towards)

        run_threaded([part for part in parts if part[0].size], scale, BAND_THREADS)
        return weights

    def _seen_from_behind(self, gbuffer):
        """Per part of the claims (_parts), the (claims, (k, 3) sender normals, (k, 3) unit vectors
        from sender to receiver) whose receiver lies behind the sender's tangent plane: found once
        per transport, whatever fit each bounce scales them by."""

        if self._behind is not None:
            return self._behind
        # per padded pixel, rows of [normal, normal . position] (16 bytes: the senders are read at
        # random, so the narrower the row the faster) and of its position, read only for the claims
        # behind; per receiver its position: the traced grid is small, the claims many
        planes = np.empty((gbuffer.position_pad.shape[1], 4), np.float32)
        planes[:, :3] = gbuffer.normal_pad.T
        planes[:, 3] = np.einsum("cp,cp->p", gbuffer.normal_pad, gbuffer.position_pad)
        sender_positions = np.ascontiguousarray(gbuffer.position_pad.T)
        positions = np.ascontiguousarray(gbuffer.unpadded(gbuffer.position_pad).reshape(3, -1).T)
        parts = self._parts()
        found = [None] * len(parts)

        def find(index):
            part = parts[index]
            sender = self.sender[part]
            plane = planes.take(sender, axis=0)
            receiver = positions.take(self.receiver[part], axis=0)
            # n . receiver written out (einsum over these rows took twice as long), the same sums
            along_normal = plane[:, 0] * receiver[:, 0]
            along_normal += plane[:, 1] * receiver[:, 1]
            along_normal += plane[:, 2] * receiver[:, 2]
            behind = np.flatnonzero(along_normal <= plane[:, 3])
            found[index] = (behind + part.start, plane.take(behind, axis=0)[:, :3],
                            towards_receivers(receiver.take(behind, axis=0),
                                              sender_positions.take(sender.take(behind), axis=0)))

        run_threaded(range(len(parts)), find, BAND_THREADS)
        self._behind = found
        return self._behind

    def gathered(self, weights, sent_pad, columns: int) -> np.ndarray:
        """(3, columns) float32: sum over each receiver's claims of weight x what the sender sends
        (sent_pad (3, padded pixels)), the raw Indirect before Bounce's scale; summed in claim
        order, the same on any thread count."""
        out = np.zeros((3, columns), np.float32)
        if not self.size:
            return out
        first, receivers = self.runs()

        def gather(part):
            # a channel at a time: flat gathers and flat sums, 2.3x faster on two threads than
            # (K, 3) rows summed along their first axis (the same sums, in the same order)
            senders, part_weights = self.sender[part], weights[part]
            runs = slice(*np.searchsorted(first, (part.start, part.stop)))
            starts, columns_of_runs = first[runs] - part.start, receivers[runs]
            for channel in range(3):
                light = sent_pad[channel].take(senders)
                light *= part_weights
                out[channel, columns_of_runs] = np.add.reduceat(light, starts)

        run_threaded(self._parts(), gather, BAND_THREADS)
        return out

    def _parts(self) -> list:
        """Slices of the claims for threads, each starting where a receiver's run does, of about
        PART_CLAIMS each: a part's gathered rows stay in cache and their memory is reused, where
        one part per thread (tens of MB at 1080p) was fresh pages every time."""
        first, _ = self.runs()
        targets = list(range(PART_CLAIMS, self.size, PART_CLAIMS))
        cuts = [0] + [int(first[j]) if j < first.size else self.size
                      for j in np.searchsorted(first, targets)] + [self.size]
        return [slice(a, b) for a, b in zip(cuts, cuts[1:]) if b > a]
