# Stage 1-2: read the raw marker file, fill gaps, filter, pelvis centre and subject frame.


rule ingest:
    input:
        raw=lambda w: COHORT[w.subject]["raw"],
    output:
        markers=R("markers"),
        pelvis=R("pelvis"),
    log:
        **stage_log("ingest"),
    benchmark:
        R("benchmark", stage="ingest")
    params:
        wm=WM,
        out=lambda w, output: os.path.dirname(output.pelvis),
        settings=stage_settings("ingest"),
        options=sheet_options("ingest"),
        version=WAISTMODEL_VERSION,
    shell:
        "{params.wm} ingest {input.raw:q} --out {params.out:q} --subject {wildcards.subject}"
        " {params.options} --settings {params.settings:q} --record {log.record:q}"
        " > {log.log:q} 2>&1"
