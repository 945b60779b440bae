# Stage 8: the subject's self-contained HTML report.


rule report:
    input:
        pelvis=trial_pelvis,
        cycles=R("cycles"),
        model=R("model"),
        plan=R("plan"),
        trajectory=R("trajectory"),
        grid=R("grid"),
        methods=R("methods"),
        cables=R("cables"),
        summary=R("cables_summary"),
        executions=unit_executions,
    output:
        report(
            R("report"),
            caption="../report/subject.rst",
            category="Subjects",
        ),
    log:
        **stage_log("report"),
    benchmark:
        R("benchmark", stage="report")
    params:
        wm=WM,
        dir=lambda w, input: os.path.dirname(input.model),
        options=sheet_options("report"),
        version=WAISTMODEL_VERSION,
    shell:
        "{params.wm} report {params.dir:q} --out {output:q} {params.options}"
        " --record {log.record:q} > {log.log:q} 2>&1"
