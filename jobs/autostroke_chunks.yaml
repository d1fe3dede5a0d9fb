# Open Job Description template: texture a shot with Autostroke, one task per chunk of
# frames.  Each task runs `python -m autostroke_farm chunk`, which needs only the style
# file, the reference sequence and its frame range, and writes one result file per frame
# (atomically; a retried task rewrites the same bytes).  Validate and run locally with
# openjd-cli:
#   openjd check jobs/autostroke_chunks.yaml
#   openjd run jobs/autostroke_chunks.yaml --step TextureChunks \
#       -p StyleFile=style.npz -p Sequence='shot/frame_####.png' -p OutputDir=out \
#       -p FirstFrame=1 -p LastFrame=96 -p ChunkSize=24 --task-param ChunkStart=25
specificationVersion: jobtemplate-2023-09
name: Autostroke texture {{Param.FirstFrame}}-{{Param.LastFrame}}
parameterDefinitions:
  - name: StyleFile
    type: PATH
    objectType: FILE
    dataFlow: IN
    description: The source frame's style (core.shotfiles.save_style).
  - name: Sequence
    type: PATH
    description: The reference sequence, a frame_####.png pattern, a folder or a movie
      (a path, so a relative one is made absolute where the job is submitted, as the
      style file and the output folder are; a task runs in a session folder of its own).
      It has no dataFlow, since a pattern names no one file a job attachment could upload.
  - name: OutputDir
    type: PATH
    objectType: DIRECTORY
    dataFlow: OUT
    description: Where the per-frame result files go.
  - name: FirstFrame
    type: INT
    default: 1
  - name: LastFrame
    type: INT
  - name: ChunkSize
    type: INT
    default: 24
    minValue: 1
  - name: Boil
    type: STRING
    default: hold
    allowedValues: [hold, every frame, on twos, on threes, on fours, every 2, every 3,
                    every 4]
  - name: Python
    type: STRING
    default: python
    description: The interpreter that has Autostroke installed (pip install .[farm]), on
      the PATH or by an absolute path (a task runs in a session folder of its own).
steps:
  - name: TextureChunks
    parameterSpace:
      taskParameterDefinitions:
        - name: ChunkStart
          type: INT
          range: "{{Param.FirstFrame}}-{{Param.LastFrame}}:{{Param.ChunkSize}}"
    script:
      actions:
        onRun:
          command: "{{Param.Python}}"
          args:
            - "-m"
            - "autostroke_farm"
            - "chunk"
            - "--style"
            - "{{Param.StyleFile}}"
            - "--sequence"
            - "{{Param.Sequence}}"
            - "--out"
            - "{{Param.OutputDir}}"
            - "--first"
            - "{{Task.Param.ChunkStart}}"
            - "--count"
            - "{{Param.ChunkSize}}"
            - "--last"
            - "{{Param.LastFrame}}"
            - "--boil"
            - "{{Param.Boil}}"
