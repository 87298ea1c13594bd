"""The previous frame's layers, for a frame whose passes, camera, settings and world are the
previous one's (compute_ssdo's reuse): a render of a still camera over an animation, or a
re-run with nothing changed, is not lit again. Compared by digest, so nothing large is kept but
the layers themselves."""

from __future__ import annotations

import hashlib
from dataclasses import replace

import numpy as np

from ..scene.environment import EquirectEnvironment, UniformEnvironment
from .result import SKIP_REUSED, SSDOResult

# The fingerprint reads one pixel in FINGERPRINT_ROWS x FINGERPRINT_COLS of every input image.
FINGERPRINT_ROWS, FINGERPRINT_COLS = 7, 13
_DIGEST_ROWS = 64


class FrameInputs:
    """Everything compute_ssdo's layers depend on: the images, and a header of the rest (camera,
    settings but the worker count, which changes no bit, the world's colour, the AO request)."""

    def __init__(self, position, normal, radiance, mask, albedo, camera, settings, environment, ao):
        self.images = [position, normal, radiance, mask, albedo,
                       environment.image if isinstance(environment, EquirectEnvironment) else None]
        world = environment.color.tobytes() if isinstance(environment, UniformEnvironment) else b"map"
        self.header = b"|".join([
            repr((camera.width, camera.height, replace(settings, threads=0), bool(ao))).encode(),
            np.asarray(camera.world_to_camera, np.float64).tobytes(),
            np.asarray(camera.world_to_ndc, np.float64).tobytes(), world])

    def _described(self, hasher):
        hasher.update(self.header)
        for image in self.images:
            hasher.update(b"none" if image is None else repr((np.shape(image), np.asarray(image).dtype.str)).encode())

    def fingerprint(self) -> bytes:
        """A cheap digest of a sparse grid of every image's pixels: frames that differ there differ."""
        hasher = hashlib.sha1()
        self._described(hasher)
        for image in self.images:
            if image is not None:
                hasher.update(np.ascontiguousarray(np.asarray(image)[::FINGERPRINT_ROWS, ::FINGERPRINT_COLS]))
        return hasher.digest()

    def digest(self) -> bytes:
        """SHA-256 of every byte of the inputs (row blocks, so no whole-frame copy is made)."""
        hasher = hashlib.sha256()
        self._described(hasher)
        for image in self.images:
            if image is not None:
                image = np.asarray(image)
                for top in range(0, image.shape[0], _DIGEST_ROWS):
                    hasher.update(np.ascontiguousarray(image[top:top + _DIGEST_ROWS]))
        return hasher.digest()


class PreviousFrame:
    """The last frame lit in this process, so that a still (a static shot, --frames over one
    frame) is lit once.

    Every frame leaves its fingerprint (a sparse sample: about a millisecond at 1080p). Only a
    frame whose fingerprint equals the previous one's is digested whole (SHA-256 of every input
    byte, about 60 ms at 1080p) and keeps a copy of its layers; the next frame with that digest
    gets copies of them. So a changing shot pays for the fingerprint alone, and a still is lit
    twice (its first two frames), then reused."""

    def __init__(self):
        self.clear()

    def clear(self):
        self.fingerprint, self.digest, self.result = None, None, None

    def recall(self, inputs: FrameInputs) -> SSDOResult | None:
        self.candidate = inputs.fingerprint()
        self.candidate_digest = None
        if self.candidate != self.fingerprint:
            return None
        self.candidate_digest = inputs.digest()
        if self.result is None or self.candidate_digest != self.digest:
            return None
        kept = self.result
        # no march ran for these layers: none ran compiled
        stats = dict(kept.stats, skipped=kept.stats["skipped"] + [SKIP_REUSED], reused=True, compiled_march=False)
        return SSDOResult(direct=kept.direct.copy(), indirect=kept.indirect.copy(), ao=kept.ao.copy(), stats=stats)

    def remember(self, inputs: FrameInputs, result: SSDOResult) -> None:
        self.fingerprint, self.digest = self.candidate, self.candidate_digest
        self.result = None if self.digest is None else SSDOResult(
            direct=result.direct.copy(), indirect=result.indirect.copy(), ao=result.ao.copy(), stats=dict(result.stats))


PREVIOUS_FRAME = PreviousFrame()
