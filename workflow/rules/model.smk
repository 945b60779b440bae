# Stage 3: cycles, fourier1 fits, rationality judgments, the unit's waist model and feature
# points. The cycles of every trial of the unit are pooled, judged together and averaged; the
# sheet's leg length reached pelvis.parquet at ingest, its exclusions arrive through the options.


rule model:
    input:
        pelvis=trial_pelvis,
    output:
        cycles=R("cycles"),
        model=R("model"),
    log:
        **stage_log("model"),
    benchmark:
        R("benchmark", stage="model")
    params:
        wm=WM,
        dirs=lambda w, input: " ".join(
            shlex.quote(os.path.dirname(p)) for p in input.pelvis
        ),
        out=lambda w, output: os.path.dirname(output.model),
        settings=stage_settings("model"),
        options=sheet_options("model"),
        version=WAISTMODEL_VERSION,
    shell:
        "{params.wm} model {params.dirs} --out {params.out:q} {params.options}"
        " --settings {params.settings:q} --record {log.record:q} > {log.log:q} 2>&1"
