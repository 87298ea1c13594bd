"""Render SSDO (`bpy.ops.ssdo.render`): passes if needed, kernel, layers into Blender.

execute() is the plain synchronous call (background, farms, headless bpy). invoke() in a UI
steps the same pipeline from a timer, with the kernel on a worker thread, so the interface
stays responsive (progress in the status bar, the wait cursor) and Esc cancels cleanly between
stages and within the kernel; the pass render itself is Blender's and blocks as a render does.
The scene is restored either way.
"""

import traceback

import bpy

from ssdo_addon import SSDOInputError

from ..pipeline.run import SSDORun, has_cached

TIMER_SECONDS = 0.05


def report_failure(operator, error) -> None:
    if isinstance(error, SSDOInputError):
        operator.report({"ERROR"}, f"SSDO: {error}")
    else:
        traceback.print_exc()
        operator.report({"ERROR"}, f"SSDO failed ({type(error).__name__}: {error}); see the console")


def camera_poll(cls, context) -> bool:
    """Greyed out, with the reason in the tooltip, when the scene has no camera to render from."""
    scene = context.scene
    if scene is None or scene.camera is None:
        cls.poll_message_set("The scene has no active camera: add one or pick it in Scene Properties")
        return False
    return True


class _PipelineOperator:
    """What both operators share; a mixin, because a registered operator class must not be
    subclassed by another registered one."""

    bl_options = {"REGISTER"}
    rerun_only = False

    def _run(self, context, modal: bool = False):
        return SSDORun(context.scene, context.view_layer, report=self._report, rerun_only=self.rerun_only,
                       progress=None if modal else self._progress, lighting_in_thread=modal)

    def _report(self, level, message):
        if bpy.app.background:
            print(f"SSDO: {message}", flush=True)
        elif level != "INFO":
            self.report({level}, message)

    def _progress(self, fraction):
        wm = bpy.context.window_manager
        if wm is not None:
            wm.progress_update(int(40 + 50 * fraction))

    def execute(self, context):
        wm = context.window_manager
        wm.progress_begin(0, 100)
        run = self._run(context)
        try:
            for index, stage in enumerate(run.stages()):
                self._report("INFO", f"{stage}...")
                wm.progress_update(index * 20)
        except Exception as error:
            report_failure(self, error)
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        self.report({"INFO"}, f"SSDO done: {run.summary()}")
        return {"FINISHED"}

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        self._pipeline = self._run(context, modal=True)
        self._stages = self._pipeline.stages()
        self._timer = context.window_manager.event_timer_add(TIMER_SECONDS, window=context.window)
        context.window_manager.progress_begin(0, 100)
        context.window.cursor_modal_set("WAIT")
        context.window_manager.modal_handler_add(self)
        self._step = 0
        self._stage = None
        return {"RUNNING_MODAL"}

    def _finish(self, context):
        """Every way out of the modal run (done, failed, Esc) leaves no timer, progress or status text."""
        context.window_manager.event_timer_remove(self._timer)
        context.window_manager.progress_end()
        if context.window is not None:
            context.window.cursor_modal_restore()
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def modal(self, context, event):
        if event.type == "ESC":
            self._stages.close()  # runs the pipeline's finally: settings restored
            self._finish(context)
            self.report({"WARNING"}, "SSDO cancelled")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            stage = next(self._stages)
            if stage != self._stage:      # the kernel's stage comes again each tick while it runs
                self._stage, self._step = stage, self._step + 1
            fraction = self._pipeline.fraction if stage == SSDORun.STAGES[3] else 0.0
            context.window_manager.progress_update(int((self._step - 1 + fraction) * 20))
            shown = f"{stage} {int(100 * fraction)} %" if fraction else stage
            context.workspace.status_text_set(f"SSDO: {shown}... (Esc to cancel)")
            return {"RUNNING_MODAL"}
        except StopIteration:
            self._finish(context)
            self.report({"INFO"}, f"SSDO done: {context.scene.ssdo.last_report}")
            return {"FINISHED"}
        except Exception as error:
            self._finish(context)
            report_failure(self, error)
            return {"CANCELLED"}


class SSDO_OT_render(_PipelineOperator, bpy.types.Operator):
    """Render the passes SSDO needs (only when the scene changed), compute SSDO, and write the layers"""

    bl_idname = "ssdo.render"
    bl_label = "Render SSDO"

    @classmethod
    def poll(cls, context):
        return camera_poll(cls, context)


class SSDO_OT_update(_PipelineOperator, bpy.types.Operator):
    """Re-run only the SSDO kernel on the cached passes (after changing samples, radius, bounce...)"""

    bl_idname = "ssdo.update"
    bl_label = "Re-run Kernel"
    rerun_only = True

    @classmethod
    def poll(cls, context):
        if not camera_poll(cls, context):
            return False
        if not has_cached(context.scene):
            cls.poll_message_set("Nothing to re-run yet: use Render SSDO first")
            return False
        return True
