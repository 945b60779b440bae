# Stage 3: cycles, fourier1 fits, rationality judgments, the subject's waist model and feature
# points. The sheet's leg length reached pelvis.parquet at ingest.


rule model:
    input:
        pelvis=R("pelvis"),
    output:
        cycles=R("cycles"),
        model=R("model"),
    log:
        **stage_log("model"),
    benchmark:
        R("benchmark", stage="model")
    params:
        wm=WM,
        dir=lambda w, input: os.path.dirname(input.pelvis),
        settings=stage_settings("model"),
        version=WAISTMODEL_VERSION,
    shell:
        "{params.wm} model {params.dir:q} --settings {params.settings:q}"
        " --record {log.record:q} > {log.log:q} 2>&1"
