# SSDO for Blender on a render farm: render and light the frames of a .blend.
# Open Job Description, job template specification 2023-09 (AWS Deadline Cloud runs it; `openjd run`
# runs it on one machine). A shot is lit in two steps: Trace renders and lights each chunk of
# frames alone (one Blender start a chunk) into OutputDir/.ssdo-shot; Finish, once every chunk is
# traced, finishes each frame with the light of its Shot Window's frames and writes it; Clean
# removes the folder. Any chunking gives the same bits as one `render --frames` run.
#
#   openjd run farm/ssdo.openjd.yaml -p SceneFile=$PWD/sample_blends/cornell_box.blend \
#       -p Frames=1-3 -p OutputDir=$PWD/out/farm -p AddonDir=$PWD -p Python=$PWD/.venv/bin/python
specificationVersion: jobtemplate-2023-09
extensions:
  - TASK_CHUNKING
name: "SSDO render: {{RawParam.SceneFile}}"
description: >
  Renders each frame's passes with Blender's Python module and lights them with SSDO, writing
  <OutputDir>/<scene>_<frame>.exr (the SSDO layers, the finished frame, the camera) and the finished
  frame's PNG, each atomically, each frame lit with what its shot's neighbouring frames see. Frames
  whose outputs are complete are skipped unless Overwrite is true.
parameterDefinitions:
  - name: SceneFile
    type: PATH
    objectType: FILE
    dataFlow: IN
    description: The .blend file to render (it is never written).
  - name: Frames
    type: STRING
    default: "1"
    description: "Frames, as an Open Job Description range: 1-100, 1-100:5 or 1,3,5-7."
  - name: OutputDir
    type: PATH
    objectType: DIRECTORY
    dataFlow: OUT
    description: Folder for the frames' EXRs and PNGs (made if missing).
  - name: FramesPerTask
    type: INT
    default: 5
    minValue: 1
    description: How many frames one task renders in one Blender start.
  # BEGIN declared settings (farm/declared_settings.py)
  - name: Mode
    type: STRING
    default: ""
    allowedValues: ["", "classic", "marched", "bitmask"]
    description: "How the light is found: Bitmask, the default, is the most accurate; empty keeps the scene setting."
  - name: Samples
    type: STRING
    default: ""
    description: "Directions traced per pixel: more is smoother and slower; empty keeps the scene setting."
  - name: Radius
    type: STRING
    default: ""
    description: "How far light and shadow reach, in scene units; 0 reaches the whole frame (Bitmask only); empty keeps the scene setting."
  - name: Bounce
    type: STRING
    default: ""
    description: "Strength of the bounced light, 1 being physical; 0 turns it off; empty keeps the scene setting."
  - name: DiffuseBounces
    type: STRING
    default: ""
    description: "How many times light bounces between the surfaces in view (one without a Diffuse Color pass); empty keeps the scene setting."
  - name: Steps
    type: STRING
    default: ""
    description: "Steps along each direction: more finds thinner objects and costs more (not Classic); empty keeps the scene setting."
  - name: Thickness
    type: STRING
    default: ""
    description: "How deep each surface is taken to be: light passes behind thinner objects; 0 is solid; empty keeps the scene setting."
  - name: Resolution
    type: STRING
    default: ""
    allowedValues: ["", "auto", "full", "half", "quarter"]
    description: "Trace the light on a coarser grid and refine it along the image's edges; empty keeps the scene setting."
  - name: Denoise
    type: STRING
    default: ""
    allowedValues: ["", "true", "false"]
    description: "Smooth SSDO's noise along surfaces; off shows the raw estimate; empty keeps the scene setting."
  - name: Smoothing
    type: STRING
    default: ""
    description: "How far Denoise Lighting smooths, each level twice as far as the one before; empty keeps the scene setting."
  - name: Seed
    type: STRING
    default: ""
    description: "The noise pattern's seed: the same seed gives the same image; empty keeps the scene setting."
  - name: WorldLight
    type: STRING
    default: ""
    allowedValues: ["", "auto", "traced", "screen"]
    description: "Where the world's own light on the scene comes from; empty keeps the scene setting."
  - name: PassEngine
    type: STRING
    default: ""
    allowedValues: ["", "cycles", "eevee", "scene"]
    description: "The engine that renders the passes SSDO reads; empty keeps the scene setting."
  - name: PassSamples
    type: STRING
    default: ""
    description: "Samples of the pass render's light: more gives a cleaner bounce and takes longer; empty keeps the scene setting."
  - name: DenoisePasses
    type: STRING
    default: ""
    allowedValues: ["", "true", "false"]
    description: "Denoise the Cycles pass render's light, so few samples give clean shadows; empty keeps the scene setting."
  - name: FilteredFrame
    type: STRING
    default: ""
    allowedValues: ["", "true", "false"]
    description: "Render the frame once more as the scene sets it, for smooth edges, glossy and transparency; empty keeps the scene setting."
  - name: GuardBand
    type: STRING
    default: ""
    description: "Render the passes with a border of this share around the frame, so what lies just outside it counts; empty keeps the scene setting."
  - name: ContextView
    type: STRING
    default: ""
    description: "Also render a coarse view this share wider on every side, so what lies beyond the frame lights and shadows it; empty keeps the scene setting."
  - name: AutoContext
    type: STRING
    default: ""
    allowedValues: ["", "true", "false"]
    description: "With no Guard Band or Context View set, render a 25 % context view where surfaces run on past the frame; empty keeps the scene setting."
  - name: AoLayer
    type: STRING
    default: ""
    allowedValues: ["", "true", "false"]
    description: "Also write SSDO AO, plain ambient occlusion, for comparison or compositing; empty keeps the scene setting."
  - name: ExrPasses
    type: STRING
    default: ""
    allowedValues: ["", "true", "false"]
    description: "Also carry the passes in the EXR, so that it can be lit again (larger, slower to write); empty keeps the scene setting."
  - name: ExrCodec
    type: STRING
    default: ""
    allowedValues: ["", "zip", "zips", "piz", "rle", "none", "dwaa", "dwab"]
    description: "How the EXR is compressed; empty keeps the scene setting."
  - name: ShotWindow
    type: STRING
    default: ""
    description: "Frames either side whose view of the same surfaces each frame's light is averaged with; 0 lights each frame alone; empty keeps the scene setting."
  # END declared settings
  - name: Overwrite
    type: STRING
    default: "false"
    allowedValues: ["false", "true"]
    description: Render frames again even when their outputs are complete.
  - name: AddonDir
    type: PATH
    objectType: DIRECTORY
    dataFlow: IN
    description: The SSDO for Blender source folder on the worker (holds ssdo_addon/ and the add-on).
  - name: Python
    type: STRING
    default: python3
    description: A Python with bpy, numpy and openimageio (e.g. the project's .venv/bin/python); checked on each worker before its first frame.
jobEnvironments:
  - name: CheckPython
    description: >
      Once per worker, before its first frame: the Python parameter must name a Python that has
      bpy, numpy and openimageio; if not, one line says what to install and how, and no frame runs.
    script:
      actions:
        onEnter:
          command: bash
          args: ["{{Env.File.Check}}"]
      embeddedFiles:
        - name: Check
          type: TEXT
          data: |
            cd "{{Param.AddonDir}}" 2>/dev/null || { echo "ssdo: error: AddonDir {{Param.AddonDir}} is not a folder"; exit 2; }
            if ! command -v "{{Param.Python}}" >/dev/null; then
              echo "ssdo: error: Python {{Param.Python}} is not on this worker; set the Python parameter to a Python with bpy, numpy and openimageio (e.g. the project's .venv/bin/python)"
              exit 2
            fi
            exec "{{Param.Python}}" ssdo_addon/commands/requirements.py numpy OpenImageIO bpy 2>&1
steps:
  - name: Trace
    parameterSpace:
      taskParameterDefinitions:
        - name: Frame
          type: CHUNK[INT]
          range: "{{Param.Frames}}"
          chunks:
            defaultTaskCount: "{{Param.FramesPerTask}}"
            rangeConstraint: NONCONTIGUOUS
    script:
      actions:
        onRun:
          command: bash
          args: ["{{Task.File.Run}}"]
      embeddedFiles:
        - name: Run
          type: TEXT
          data: |
            set -u
            cd "{{Param.AddonDir}}" || { echo "ssdo: error: AddonDir {{Param.AddonDir}} is not a folder"; exit 2; }
            args=(render "{{Param.SceneFile}}" --out "{{Param.OutputDir}}" --frames "{{Task.Param.Frame}}"
                  --shot "{{Param.Frames}}" --stage trace --records "{{Param.OutputDir}}/.ssdo-shot")
            # BEGIN declared settings (farm/declared_settings.py)
            [ -n "{{Param.Mode}}" ] && args+=(--mode "{{Param.Mode}}")
            [ -n "{{Param.Samples}}" ] && args+=(--samples "{{Param.Samples}}")
            [ -n "{{Param.Radius}}" ] && args+=(--radius "{{Param.Radius}}")
            [ -n "{{Param.Bounce}}" ] && args+=(--bounce "{{Param.Bounce}}")
            [ -n "{{Param.DiffuseBounces}}" ] && args+=(--diffuse-bounces "{{Param.DiffuseBounces}}")
            [ -n "{{Param.Steps}}" ] && args+=(--steps "{{Param.Steps}}")
            [ -n "{{Param.Thickness}}" ] && args+=(--thickness "{{Param.Thickness}}")
            [ -n "{{Param.Resolution}}" ] && args+=(--resolution "{{Param.Resolution}}")
            [ "{{Param.Denoise}}" = "true" ] && args+=(--denoise)
            [ "{{Param.Denoise}}" = "false" ] && args+=(--no-denoise)
            [ -n "{{Param.Smoothing}}" ] && args+=(--smoothing "{{Param.Smoothing}}")
            [ -n "{{Param.Seed}}" ] && args+=(--seed "{{Param.Seed}}")
            [ -n "{{Param.WorldLight}}" ] && args+=(--world-light "{{Param.WorldLight}}")
            [ -n "{{Param.PassEngine}}" ] && args+=(--pass-engine "{{Param.PassEngine}}")
            [ -n "{{Param.PassSamples}}" ] && args+=(--pass-samples "{{Param.PassSamples}}")
            [ "{{Param.DenoisePasses}}" = "true" ] && args+=(--denoise-passes)
            [ "{{Param.DenoisePasses}}" = "false" ] && args+=(--no-denoise-passes)
            [ "{{Param.FilteredFrame}}" = "true" ] && args+=(--filtered-frame)
            [ "{{Param.FilteredFrame}}" = "false" ] && args+=(--no-filtered-frame)
            [ -n "{{Param.GuardBand}}" ] && args+=(--guard-band "{{Param.GuardBand}}")
            [ -n "{{Param.ContextView}}" ] && args+=(--context-view "{{Param.ContextView}}")
            [ "{{Param.AutoContext}}" = "true" ] && args+=(--auto-context)
            [ "{{Param.AutoContext}}" = "false" ] && args+=(--no-auto-context)
            [ "{{Param.AoLayer}}" = "true" ] && args+=(--ao-layer)
            [ "{{Param.AoLayer}}" = "false" ] && args+=(--no-ao-layer)
            [ "{{Param.ExrPasses}}" = "true" ] && args+=(--exr-passes)
            [ "{{Param.ExrPasses}}" = "false" ] && args+=(--no-exr-passes)
            [ -n "{{Param.ExrCodec}}" ] && args+=(--exr-codec "{{Param.ExrCodec}}")
            [ -n "{{Param.ShotWindow}}" ] && args+=(--shot-window "{{Param.ShotWindow}}")
            # END declared settings
            [ "{{Param.Overwrite}}" = "true" ] || args+=(--skip-existing)
            exec "{{Param.Python}}" "{{Param.AddonDir}}" "${args[@]}" 2>&1
  - name: Finish
    dependencies:
      - dependsOn: Trace
    parameterSpace:
      taskParameterDefinitions:
        - name: Frame
          type: CHUNK[INT]
          range: "{{Param.Frames}}"
          chunks:
            defaultTaskCount: "{{Param.FramesPerTask}}"
            rangeConstraint: NONCONTIGUOUS
    script:
      actions:
        onRun:
          command: bash
          args: ["{{Task.File.Run}}"]
      embeddedFiles:
        - name: Run
          type: TEXT
          data: |
            set -u
            cd "{{Param.AddonDir}}" || { echo "ssdo: error: AddonDir {{Param.AddonDir}} is not a folder"; exit 2; }
            args=(render "{{Param.SceneFile}}" --out "{{Param.OutputDir}}" --frames "{{Task.Param.Frame}}"
                  --shot "{{Param.Frames}}" --stage finish --records "{{Param.OutputDir}}/.ssdo-shot")
            # BEGIN declared settings (farm/declared_settings.py)
            [ -n "{{Param.Mode}}" ] && args+=(--mode "{{Param.Mode}}")
            [ -n "{{Param.Samples}}" ] && args+=(--samples "{{Param.Samples}}")
            [ -n "{{Param.Radius}}" ] && args+=(--radius "{{Param.Radius}}")
            [ -n "{{Param.Bounce}}" ] && args+=(--bounce "{{Param.Bounce}}")
            [ -n "{{Param.DiffuseBounces}}" ] && args+=(--diffuse-bounces "{{Param.DiffuseBounces}}")
            [ -n "{{Param.Steps}}" ] && args+=(--steps "{{Param.Steps}}")
            [ -n "{{Param.Thickness}}" ] && args+=(--thickness "{{Param.Thickness}}")
            [ -n "{{Param.Resolution}}" ] && args+=(--resolution "{{Param.Resolution}}")
            [ "{{Param.Denoise}}" = "true" ] && args+=(--denoise)
            [ "{{Param.Denoise}}" = "false" ] && args+=(--no-denoise)
            [ -n "{{Param.Smoothing}}" ] && args+=(--smoothing "{{Param.Smoothing}}")
            [ -n "{{Param.Seed}}" ] && args+=(--seed "{{Param.Seed}}")
            [ -n "{{Param.WorldLight}}" ] && args+=(--world-light "{{Param.WorldLight}}")
            [ -n "{{Param.PassEngine}}" ] && args+=(--pass-engine "{{Param.PassEngine}}")
            [ -n "{{Param.PassSamples}}" ] && args+=(--pass-samples "{{Param.PassSamples}}")
            [ "{{Param.DenoisePasses}}" = "true" ] && args+=(--denoise-passes)
            [ "{{Param.DenoisePasses}}" = "false" ] && args+=(--no-denoise-passes)
            [ "{{Param.FilteredFrame}}" = "true" ] && args+=(--filtered-frame)
            [ "{{Param.FilteredFrame}}" = "false" ] && args+=(--no-filtered-frame)
            [ -n "{{Param.GuardBand}}" ] && args+=(--guard-band "{{Param.GuardBand}}")
            [ -n "{{Param.ContextView}}" ] && args+=(--context-view "{{Param.ContextView}}")
            [ "{{Param.AutoContext}}" = "true" ] && args+=(--auto-context)
            [ "{{Param.AutoContext}}" = "false" ] && args+=(--no-auto-context)
            [ "{{Param.AoLayer}}" = "true" ] && args+=(--ao-layer)
            [ "{{Param.AoLayer}}" = "false" ] && args+=(--no-ao-layer)
            [ "{{Param.ExrPasses}}" = "true" ] && args+=(--exr-passes)
            [ "{{Param.ExrPasses}}" = "false" ] && args+=(--no-exr-passes)
            [ -n "{{Param.ExrCodec}}" ] && args+=(--exr-codec "{{Param.ExrCodec}}")
            [ -n "{{Param.ShotWindow}}" ] && args+=(--shot-window "{{Param.ShotWindow}}")
            # END declared settings
            [ "{{Param.Overwrite}}" = "true" ] || args+=(--skip-existing)
            exec "{{Param.Python}}" "{{Param.AddonDir}}" "${args[@]}" 2>&1
  - name: Clean
    dependencies:
      - dependsOn: Finish
    script:
      actions:
        onRun:
          command: bash
          args: ["{{Task.File.Run}}"]
      embeddedFiles:
        - name: Run
          type: TEXT
          data: |
            set -u
            cd "{{Param.AddonDir}}" || { echo "ssdo: error: AddonDir {{Param.AddonDir}} is not a folder"; exit 2; }
            args=(render "{{Param.SceneFile}}" --out "{{Param.OutputDir}}" --shot "{{Param.Frames}}" --stage clean --records "{{Param.OutputDir}}/.ssdo-shot")
            # BEGIN declared settings (farm/declared_settings.py)
            [ -n "{{Param.Mode}}" ] && args+=(--mode "{{Param.Mode}}")
            [ -n "{{Param.Samples}}" ] && args+=(--samples "{{Param.Samples}}")
            [ -n "{{Param.Radius}}" ] && args+=(--radius "{{Param.Radius}}")
            [ -n "{{Param.Bounce}}" ] && args+=(--bounce "{{Param.Bounce}}")
            [ -n "{{Param.DiffuseBounces}}" ] && args+=(--diffuse-bounces "{{Param.DiffuseBounces}}")
            [ -n "{{Param.Steps}}" ] && args+=(--steps "{{Param.Steps}}")
            [ -n "{{Param.Thickness}}" ] && args+=(--thickness "{{Param.Thickness}}")
            [ -n "{{Param.Resolution}}" ] && args+=(--resolution "{{Param.Resolution}}")
            [ "{{Param.Denoise}}" = "true" ] && args+=(--denoise)
            [ "{{Param.Denoise}}" = "false" ] && args+=(--no-denoise)
            [ -n "{{Param.Smoothing}}" ] && args+=(--smoothing "{{Param.Smoothing}}")
            [ -n "{{Param.Seed}}" ] && args+=(--seed "{{Param.Seed}}")
            [ -n "{{Param.WorldLight}}" ] && args+=(--world-light "{{Param.WorldLight}}")
            [ -n "{{Param.PassEngine}}" ] && args+=(--pass-engine "{{Param.PassEngine}}")
            [ -n "{{Param.PassSamples}}" ] && args+=(--pass-samples "{{Param.PassSamples}}")
            [ "{{Param.DenoisePasses}}" = "true" ] && args+=(--denoise-passes)
            [ "{{Param.DenoisePasses}}" = "false" ] && args+=(--no-denoise-passes)
            [ "{{Param.FilteredFrame}}" = "true" ] && args+=(--filtered-frame)
            [ "{{Param.FilteredFrame}}" = "false" ] && args+=(--no-filtered-frame)
            [ -n "{{Param.GuardBand}}" ] && args+=(--guard-band "{{Param.GuardBand}}")
            [ -n "{{Param.ContextView}}" ] && args+=(--context-view "{{Param.ContextView}}")
            [ "{{Param.AutoContext}}" = "true" ] && args+=(--auto-context)
            [ "{{Param.AutoContext}}" = "false" ] && args+=(--no-auto-context)
            [ "{{Param.AoLayer}}" = "true" ] && args+=(--ao-layer)
            [ "{{Param.AoLayer}}" = "false" ] && args+=(--no-ao-layer)
            [ "{{Param.ExrPasses}}" = "true" ] && args+=(--exr-passes)
            [ "{{Param.ExrPasses}}" = "false" ] && args+=(--no-exr-passes)
            [ -n "{{Param.ExrCodec}}" ] && args+=(--exr-codec "{{Param.ExrCodec}}")
            [ -n "{{Param.ShotWindow}}" ] && args+=(--shot-window "{{Param.ShotWindow}}")
            # END declared settings
            exec "{{Param.Python}}" "{{Param.AddonDir}}" "${args[@]}" 2>&1
