# SSDO for Blender on a render farm: render and light the frames of a .blend.
# Open Job Description, job template specification 2023-09 (AWS Deadline Cloud runs it; `openjd run`
# runs it on one machine). Each task renders a chunk of frames in one Blender start.
#
#   openjd run farm/ssdo.openjd.yaml -p SceneFile=$PWD/sample_blends/cornell_box.blend \
#       -p Frames=1-3 -p OutputDir=$PWD/out/farm -p AddonDir=$PWD -p Python=$PWD/.venv/bin/python
specificationVersion: jobtemplate-2023-09
extensions:
  - TASK_CHUNKING
name: "SSDO render: {{RawParam.SceneFile}}"
description: >
  Renders each frame's passes with Blender's Python module and lights them with SSDO, writing
  <OutputDir>/<scene>_<frame>.exr (passes, SSDO layers, SSDO Lit, camera) and a PNG of SSDO Lit,
  each atomically. Frames whose outputs are complete are skipped unless Overwrite is true.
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
  - name: Mode
    type: STRING
    default: ""
    allowedValues: ["", bitmask, marched, classic]
    description: Estimator; empty keeps the scene's SSDO panel setting.
  - name: Radius
    type: STRING
    default: ""
    description: Sample radius in scene units (0, the whole frame, needs bitmask); empty keeps the scene's setting.
  - name: Bounce
    type: STRING
    default: ""
    description: Indirect bounce strength (0 = off); empty keeps the scene's setting.
  - name: WorldLight
    type: STRING
    default: ""
    allowedValues: ["", auto, traced, screen]
    description: "World light: traced by the engine, in screen space, or auto (traced with Cycles passes, screen space with Eevee's); empty keeps the scene's setting."
  - name: Resolution
    type: STRING
    default: ""
    allowedValues: ["", auto, full, half, quarter]
    description: "How finely SSDO traces the light (auto: the coarsest grid with at least 120 rows); empty keeps the scene's setting."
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
            exec "{{Param.Python}}" ssdo_addon/requirements.py numpy OpenImageIO bpy 2>&1
steps:
  - name: Render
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
            args=(render "{{Param.SceneFile}}" --out "{{Param.OutputDir}}" --frames "{{Task.Param.Frame}}")
            [ -n "{{Param.Mode}}" ] && args+=(--mode "{{Param.Mode}}")
            [ -n "{{Param.Radius}}" ] && args+=(--radius "{{Param.Radius}}")
            [ -n "{{Param.Bounce}}" ] && args+=(--bounce "{{Param.Bounce}}")
            [ -n "{{Param.WorldLight}}" ] && args+=(--world-light "{{Param.WorldLight}}")
            [ -n "{{Param.Resolution}}" ] && args+=(--resolution "{{Param.Resolution}}")
            [ "{{Param.Overwrite}}" = "true" ] || args+=(--skip-existing)
            exec "{{Param.Python}}" -m ssdo_addon "${args[@]}" 2>&1
