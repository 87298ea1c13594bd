"""SSDO for Blender: the bpy-free engine.

    from ssdo_addon import compute_ssdo, Camera, SSDOSettings
    result = compute_ssdo(position, normal, camera, radiance=radiance,
                          environment=(0.8, 0.9, 1.0), settings=SSDOSettings(samples=16))
"""

try:
    from .config.settings import SSDOSettings
    from .errors import SSDOInputError
    from .lighting.compute import SSDOResult, compute_ssdo
    from .scene.camera import Camera
    from .scene.context import ContextView, widened_camera
    from .scene.environment import EquirectEnvironment, UniformEnvironment
except ModuleNotFoundError as error:   # `python -m ssdo_addon` in a Python without numpy: one line
    from .commands.requirements import exit_if_run_as_command

    exit_if_run_as_command(error)
    raise

__all__ = ["Camera", "ContextView", "EquirectEnvironment", "SSDOInputError", "SSDOResult", "SSDOSettings",
           "UniformEnvironment", "compute_ssdo", "widened_camera"]
__version__ = "0.1.0"
