# SSDO for Blender on a render farm: light already-rendered multilayer EXRs (any renderer's, in
# Blender's pass names) with the `passes` command, one task per frame. No Blender needed.
#
#   openjd run farm/ssdo_passes.openjd.yaml -p InputPattern=$PWD/sample_blends/cornell_passes.exr \
#       -p Frames=1 -p OutputDir=$PWD/out/farm_exr -p AddonDir=$PWD -p Python=$PWD/.venv/bin/python
specificationVersion: jobtemplate-2023-09
name: "SSDO passes: {{Param.InputPattern}}"
description: >
  Lights <InputPattern> for each frame (#### in it is the frame number, zero-padded) and writes
  <OutputDir>/<input name>_ssdo.exr (SSDO Direct, Indirect, AO, Lit) and a PNG preview of SSDO Lit,
  atomically. Frames whose outputs are complete are skipped unless Overwrite is true.
parameterDefinitions:
  - name: InputPattern
    type: STRING
    description: "Path of the pass EXRs, #### standing for the frame number, e.g. /shots/010/passes_####.exr."
  - name: Frames
    type: STRING
    default: "1"
    description: "Frames, as an Open Job Description range: 1-100, 1-100:5 or 1,3,5-7."
  - name: OutputDir
    type: PATH
    objectType: DIRECTORY
    dataFlow: OUT
  - name: DirectWithoutWorld
    type: STRING
    default: "false"
    allowedValues: ["false", "true"]
    description: The EXRs' Diffuse Direct holds no world light (a black-world render); SSDO then adds WorldColor.
  - name: WorldColor
    type: STRING
    default: "1,1,1"
    description: "Uniform world radiance R,G,B, used with DirectWithoutWorld."
  - name: Overwrite
    type: STRING
    default: "false"
    allowedValues: ["false", "true"]
  - name: AddonDir
    type: PATH
    objectType: DIRECTORY
    dataFlow: IN
    description: The SSDO for Blender source folder on the worker.
  - name: Python
    type: STRING
    default: python3
    description: A Python with numpy and openimageio; checked on each worker before its first frame.
jobEnvironments:
  - name: CheckPython
    description: >
      Once per worker, before its first frame: the Python parameter must name a Python that has
      numpy and openimageio; if not, one line says what to install and how, and no frame runs.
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
              echo "ssdo: error: Python {{Param.Python}} is not on this worker; set the Python parameter to a Python with numpy and openimageio (e.g. the project's .venv/bin/python)"
              exit 2
            fi
            exec "{{Param.Python}}" ssdo_addon/commands/requirements.py numpy OpenImageIO 2>&1
steps:
  - name: Light
    parameterSpace:
      taskParameterDefinitions:
        - name: Frame
          type: INT
          range: "{{Param.Frames}}"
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
            pattern="{{Param.InputPattern}}"
            input="${pattern//####/$(printf %04d {{Task.Param.Frame}})}"
            name="$(basename "${input%.*}")"
            output="{{Param.OutputDir}}/${name}_ssdo.exr"
            preview="{{Param.OutputDir}}/${name}_ssdo.png"
            if [ "{{Param.Overwrite}}" != "true" ] && [ -f "$output" ] && [ -f "$preview" ]; then
              echo "ssdo: frame {{Task.Param.Frame}}: complete already, skipped ($(basename "$output"))"
              exit 0
            fi
            args=(passes "$input" -o "$output" --preview "$preview")
            if [ "{{Param.DirectWithoutWorld}}" = "true" ]; then
              args+=(--direct-without-world --world-color "{{Param.WorldColor}}")
            fi
            start=$(date +%s%N)
            "{{Param.Python}}" -m ssdo_addon "${args[@]}" 2>&1 || exit $?
            elapsed=$(( ($(date +%s%N) - start) / 1000000 ))
            echo "ssdo: frame {{Task.Param.Frame}}: wrote $output in $((elapsed / 1000)).$(printf %03d $((elapsed % 1000))) s"
