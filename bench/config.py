"""What the main run measures: its sizes, scenes and contenders, full and smoke, and the settings
every contender shares (apart from bench/run.py, so bench.pipeline can read them without the run)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Config:
    width: int
    height: int
    scenes: tuple
    reference_samples: int
    gbuffer_samples: int
    ssdo_samples: tuple
    cycles_samples: tuple
    oidn: bool
    fast_gi: bool
    scaling_sizes: tuple
    scaling_samples: tuple
    memory_check: bool
    marched: tuple = ()       # (samples, steps, radius, thickness) of the Marched contenders
    guard_bands: tuple = ()   # guard band percentages tried with the default settings
    classic_radius: float = 0.5   # pinned, so results do not move with the add-on's defaults
    bitmask: tuple = ()       # (slices, steps, radius, thickness) of the Bitmask contenders
    classic_radii: tuple = () # Classic at N=16 with these radii too: the paper's estimator at its best
    world_pass_samples: tuple = ()  # both world lights with the defaults at these pass samples
    production_size: tuple = (1920, 1080)   # the default against Classic N=16, in one run
    crawl_sizes: tuple = ((320, 240), (640, 480))   # bench.temporal: noise moving with the camera
    eevee: bool = False       # Eevee contenders (software GL here: about a minute a render)
    eevee_pass_samples: int = 16


FULL = Config(width=320, height=240, scenes=("cornell_box", "outdoor_sky", "object_on_ground", "street_canyon"),
              reference_samples=2048, gbuffer_samples=16, ssdo_samples=(4, 8, 16, 32, 64),
              cycles_samples=(1, 4, 16, 64), oidn=True, fast_gi=True,
              scaling_sizes=((256, 256), (640, 360), (1280, 720), (1920, 1080), (3840, 2160)),
              scaling_samples=(1, 2, 4, 8), memory_check=True,
              marched=((4, 8, 4.0, 1.0), (2, 16, 4.0, 1.0), (2, 32, 4.0, 1.0), (8, 16, 8.0, 1.0), (2, 16, 4.0, 0.5)),
              guard_bands=(10.0,),
              bitmask=((1, 16, 4.0, 0.6), (1, 24, 4.0, 0.6), (1, 48, 4.0, 0.6), (2, 36, 4.0, 0.6), (1, 36, 4.0, 0.5),
                       (1, 36, 4.0, 1.0), (1, 36, 8.0, 0.6), (1, 36, 2.0, 0.6)),
              classic_radii=(1.0, 2.0, 4.0), world_pass_samples=(4, 64), eevee=True)
SMOKE = Config(width=48, height=36, scenes=("cornell_box",), reference_samples=32, gbuffer_samples=4,
               ssdo_samples=(4, 8), cycles_samples=(1, 4), oidn=False, fast_gi=False,
               scaling_sizes=((64, 64), (128, 96)), scaling_samples=(1, 2), memory_check=False,
               marched=((4, 8, 4.0, 1.0),), guard_bands=(10.0,), bitmask=((1, 8, 4.0, 0.5),), classic_radii=(4.0,),
               world_pass_samples=(2,), production_size=(128, 96), crawl_sizes=((64, 48),))


# The paper's estimator as it was published: every pixel traced, its interleaving blur alone.
# The references hold one diffuse bounce (max_bounces 1), so every contender is lit with one too;
# frame_quality scores the default's own bounces against the scenes' converged frames.
ONE_BOUNCE = dict(diffuse_bounces=1)
PAPER = dict(resolution=1, smoothing=0, **ONE_BOUNCE)
RESOLUTION_LADDER = ((1, "full"), (2, "half"), (4, "quarter"))   # (factor, settings.resolution_name)


def config_from_json(kind, fields: dict):
    """A frozen config dataclass back from JSON, whose tuples (and tuples of tuples) came back as lists."""
    as_tuple = lambda v: tuple(as_tuple(x) for x in v) if isinstance(v, list) else v
    return kind(**{k: as_tuple(v) for k, v in fields.items()})
