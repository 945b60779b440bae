# Stage 1-2: read a trial's raw marker file, fill gaps, filter, pelvis centre and subject frame
# (from the trial's own standing phase, or from the static trial the sheet names). One job per
# trial: its folder is the unit's for a unit of one trial, else {unit}/trials/{trial}.


rule ingest:
    input:
        raw=lambda w: trial_of(w).raw,
        static=lambda w: [trial_of(w).static] if trial_of(w).static else [],
        sidecars=lambda w: sidecars_of(trial_of(w).raw),
    output:
        markers=R("markers", unit="{folder}"),
        pelvis=R("pelvis", unit="{folder}"),
    log:
        **stage_log("ingest", "{folder}"),
    benchmark:
        R("benchmark", unit="{folder}", stage="ingest")
    params:
        wm=WM,
        out=lambda w, output: os.path.dirname(output.pelvis),
        subject=lambda w: UNIT_OF_FOLDER[w.folder].subject,
        settings=stage_settings("ingest"),
        options=trial_options,
        content=raw_content,
        version=WAISTMODEL_VERSION,
    shell:
        "{params.wm} ingest {input.raw:q} --out {params.out:q} --subject {params.subject}"
        " {params.options} --settings {params.settings:q} --record {log.record:q}"
        " > {log.log:q} 2>&1"
