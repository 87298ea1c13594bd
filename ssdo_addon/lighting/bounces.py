"""More than one diffuse bounce (settings.diffuse_bounces): the senders' claims of one march
recorded once (transport.py) and each bounce's light sent along them, the senders' hidden
sides weighted by each bounce's own fit of light on orientation."""

from __future__ import annotations

import numpy as np

from ..base.memory import zeros
from ..estimators import kernel
from ..estimators.kernel import RawLayers
from ..estimators.transport import Transport


def estimate_with_transport(gbuffer, camera, pattern, settings, environment, albedo, progress,
                             world_bounce: bool, more_bounces: int, region=None, marches=None):
    """Bitmask's world bounce and more bounces from one march (transport.py): the march records
    its claims, and the senders' light is applied to them once per bounce.

    Bounce 1 gathers what the senders send: their own light, plus (world bounce) the world light
    the same march found on them times their albedo; bounce k + 1 gathers bounce k found on the
    senders times their albedo. The senders' hidden sides (bitmask module doc) are scaled by the fit
    of what they send in bounce 1, and in the later bounces by the fit of that plus bounce 1 found
    on them: the light passed on by then, which turns less with orientation than the lamps' (the
    object on the ground's finished frame 0.0201 -> 0.0182; no sample scene worse). The
    pre-passes did this with a march each, at a quarter of the steps.
    marches: ((visit, settings), ...) marched in turn, each receiver in one (default: every pixel
    with `settings`); the planes cover the whole grid."""
    from ..estimators.hidden_side import fit_basis, lighting_fit
    from ..estimators.sectors import SECTORS

    if marches is None:
        raw = kernel.estimate(gbuffer, camera, pattern, settings, environment, progress=progress, region=region,
                       record=True)
    else:
        raw = _marched_in_parts(gbuffer, camera, pattern, environment, progress, region, marches)
    transport, planes = raw.transport, raw.planes
    columns = planes.shape[1]
    weight = planes[7]
    found = lambda rows: np.divide(rows, weight, out=np.zeros_like(rows), where=weight > 0)

    def passed_on(light):            # (3, H*W) found on the senders -> what they send, padded
        sent = np.zeros_like(gbuffer.position_pad)
        gbuffer.unpadded(sent)[:] = light.reshape(3, gbuffer.height, gbuffer.width) * albedo
        return sent

    sent = np.array(gbuffer.radiance_pad, np.float32, copy=True)
    if world_bounce:
        sent += passed_on(found(planes[1:4]))
    basis = fit_basis(gbuffer)       # each bounce's fit, over the same pixels

    def weights_for(light):          # the claims' weights, hidden sides scaled as `light` turns
        weights = transport.with_hidden_sides(gbuffer, lighting_fit(gbuffer, light, basis), settings.hidden_side)
        weights *= np.float32(settings.bounce / SECTORS)
        return weights

    bounce = transport.gathered(weights_for(sent), sent, columns)
    total = bounce.copy()
    if more_bounces:                 # the later bounces': all the light passed on by now
        weights = weights_for(sent + passed_on(found(bounce)))
    for _ in range(more_bounces):
        bounce = transport.gathered(weights, passed_on(found(bounce)), columns)
        total += bounce
    planes[4:7] = total
    return raw


def _marched_in_parts(gbuffer, camera, pattern, environment, progress, region, marches) -> RawLayers:
    """Recorded marches over disjoint sets of receivers, as one march over the whole grid: the
    planes in flat order (background left open), the claims' receivers as the grid's pixels."""
    planes = zeros((8, gbuffer.height * gbuffer.width))
    planes[0] = 1.0
    parts = []
    for index, (visit, part_settings) in enumerate(marches):
        head = (lambda f, i=index: progress((i + f) / len(marches))) if progress else None
        raw = kernel.estimate(gbuffer, camera, pattern, part_settings, environment, progress=head, visit=visit,
                       region=region, record=True)
        order = np.flatnonzero(visit & gbuffer.valid)
        planes[:, order] = raw.planes
        # each receiver's claims stay together, as Transport's runs need
        parts.append(Transport(receiver=order.take(raw.transport.receiver).astype(np.int32),
                               sender=raw.transport.sender, weight=raw.transport.weight))
    out = RawLayers(planes)
    out.transport = Transport.joined(parts)
    return out
