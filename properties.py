"""The scene's SSDO settings: one PropertyGroup, saved with the .blend (scene.ssdo)."""

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from .ssdo_addon.recipe import DEFAULT_WORLD_LIGHT
from .ssdo_addon.settings import (MAX_BOUNCE, MAX_GUARD_BAND, MAX_PASS_SAMPLES, MAX_RADIUS, MAX_SAMPLES,
                                  MAX_SMOOTHING, MAX_STEPS, RESOLUTION_NAMES, SSDOSettings,
                                  resolution_name)

# The kernel's defaults (chosen by the benchmark) are the panel's defaults.
DEFAULTS = SSDOSettings()


class SSDOSceneSettings(bpy.types.PropertyGroup):
    """Settings of SSDO for this scene."""

    apply_on_render: BoolProperty(
        name="Apply on Render",
        description="Run SSDO after every F12 or animation render of this scene (also blender -b -a) and "
                    "write each frame's SSDO layers and lit image (SSDO Lit) to the output folder. The render's "
                    "own world light is kept; the composite holds the render as it is",
        default=False)
    samples: IntProperty(
        name="Samples", description="Hemisphere directions per pixel (slices in Bitmask mode); more is "
                                    "smoother and slower",
        default=DEFAULTS.samples, min=1, max=MAX_SAMPLES, soft_max=64)
    radius: FloatProperty(
        name="Radius", description="Longest sample step, in scene units: how far occluders and bounce "
                                   "senders can be from the receiving point. 0: the whole frame (Bitmask; "
                                   "Classic and Marched need a radius)",
        default=DEFAULTS.radius, min=0.0, max=MAX_RADIUS, soft_min=0.01, soft_max=20.0, unit="LENGTH",
        subtype="DISTANCE")
    bounce: FloatProperty(
        name="Bounce", description="Strength of the indirect bounce (scales the sender patch area); "
                                   "0 turns the indirect term off",
        default=DEFAULTS.bounce, min=0.0, max=MAX_BOUNCE, soft_max=4.0)
    world_light: EnumProperty(
        name="World Light", description="Where the world's own light on the scene comes from",
        items=(("AUTO", "Auto", "Traced with Cycles passes, Screen Space with Eevee passes (Eevee's own world "
                                "light has no traced sky shadows: the benchmark measured it worse outdoors)"),
               ("TRACED", "Traced", "The pass render keeps the world, so the engine traces its light with exact "
                                    "shadows; SSDO adds the bounce"),
               ("SCREEN", "Screen Space", "The pass render uses a black world and SSDO brings the world's light "
                                          "with screen-space visibility (SSDO Direct); no sky noise at few "
                                          "samples, but nothing off screen casts a shadow")),
        default=DEFAULT_WORLD_LIGHT.upper())
    mode: EnumProperty(
        name="Mode", description="Which estimator lights the image",
        items=(("CLASSIC", "Classic", "The paper's estimator: one point per direction within the radius, "
                                      "occluders as small patch lights"),
               ("MARCHED", "Marched", "March each direction out to the radius and take the first surface it "
                                      "meets as the sender: distant walls bounce light, free air is not sky"),
               ("BITMASK", "Bitmask", "March screen-space slices and integrate each slice's hemisphere in 32 "
                                      "sectors (visibility bitmask): every surface sample shadows and lights a "
                                      "range of directions; Samples counts slices, each two directions")),
        default=DEFAULTS.mode.upper())
    steps: IntProperty(name="Steps", description="March steps per direction (Marched and Bitmask modes); cost grows linearly",
                       default=DEFAULTS.steps, min=1, max=MAX_STEPS)
    thickness: FloatProperty(
        name="Thickness", description="Assumed depth of each visible surface; light passes behind thinner "
                                      "objects. 0 treats every surface as infinitely thick (as the paper)",
        default=DEFAULTS.thickness, min=0.0, soft_max=10.0, unit="LENGTH", subtype="DISTANCE")
    resolution: EnumProperty(
        name="Resolution", description="Trace the light on a coarser grid and bring it back along the "
                                       "image's edges (as Eevee's ray-tracing resolution)",
        items=(("AUTO", "Auto", "The coarsest of the grids below with at least 120 rows: full for small "
                                "previews, half at 320x240, quarter from 480 rows up"),
               ("FULL", "Full", "Trace every pixel"),
               ("HALF", "Half", "Trace one pixel in 2x2"),
               ("QUARTER", "Quarter", "Trace one pixel in 4x4")),
        default=resolution_name(DEFAULTS.resolution).upper())
    denoise: BoolProperty(
        name="Denoise", description="Geometry-aware blur over the interleaved sample pattern, then the "
                                    "edge-aware smoothing; off gives the raw per-pixel estimate",
        default=True)
    smoothing: IntProperty(
        name="Smoothing", description="Levels of the edge-aware a-trous filter after the pattern blur; each "
                                      "doubles its reach. 0 keeps the paper's blur alone",
        default=DEFAULTS.smoothing, min=0, max=MAX_SMOOTHING)
    seed: IntProperty(name="Seed", description="Sample pattern seed; the same seed gives the same image",
                      default=0, min=0)
    gbuffer_engine: EnumProperty(
        name="Pass Engine", description="Engine that renders the passes SSDO reads",
        items=(("CYCLES", "Cycles", "Render the passes with Cycles (CPU or GPU)"),
               ("EEVEE", "Eevee", "Render the passes with Eevee (fast on a GPU)")),
        default="CYCLES")
    gbuffer_samples: IntProperty(
        name="Pass Samples", description="Render samples for the direct light pass (the G-buffer itself "
                                         "needs one); more gives a cleaner bounce",
        default=16, min=1, max=MAX_PASS_SAMPLES, soft_max=256)
    denoise_passes: BoolProperty(
        name="Denoise Pass Light", description="Denoise the Cycles pass render's direct light (lamps and a traced "
                                               "sky) with OpenImageDenoise, so few samples give clean shadows",
        default=True)
    filtered_frame: BoolProperty(
        name="Filtered Frame", description="Render the frame's own image once more as the scene sets it (its pixel "
                                           "filter, glossy, transmission, film), without a diffuse bounce, for the "
                                           "finished frame (SSDO Combined): smooth edges and everything not diffuse. "
                                           "Off, the finished frame comes from the pass render: aliased edges, no "
                                           "glossy or transmission bounces",
        default=True)
    guard_band: FloatProperty(
        name="Guard Band", description="Render the passes with a border of this share of the frame on every "
                                       "side, so that occluders and senders just outside the frame count; the "
                                       "layers are cropped back to the frame",
        default=0.0, min=0.0, max=MAX_GUARD_BAND, soft_max=25.0, subtype="PERCENTAGE")
    output_compositor: BoolProperty(
        name="Compositor", description="Add or update the SSDO node group in the compositor, wired to the output",
        default=True)
    output_exr: BoolProperty(
        name="EXR", description="Write a multilayer EXR with the passes, the SSDO layers and the camera, "
                                "which `python -m ssdo_addon passes` can re-run",
        default=False)
    output_path: StringProperty(
        name="Output", description="EXR file or folder; '#' marks the frame number, a folder gets "
                                   "ssdo_####.exr. Automatic mode writes each frame here",
        default="//ssdo/", subtype="FILE_PATH")
    last_report: StringProperty(
        name="Last Run", description="What the last SSDO run did and how long each stage took",
        default="", options={"SKIP_SAVE"})

    def kernel_settings(self) -> SSDOSettings:
        return SSDOSettings(samples=self.samples, radius=self.radius, bounce=self.bounce, seed=self.seed,
                            denoise=self.denoise, mode=self.mode.lower(), steps=self.steps,
                            thickness=self.thickness, resolution=RESOLUTION_NAMES[self.resolution.lower()],
                            smoothing=self.smoothing).validated()


classes = (SSDOSceneSettings,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.ssdo = PointerProperty(type=SSDOSceneSettings)


def unregister():
    del bpy.types.Scene.ssdo
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
