# Stage 4: the training trajectory: feature points -> constrained quintic B-spline optimum over the
# (ka, kb) grid, beside the uniform spline and the point-to-point methods (docs: Method).


rule plan:
    input:
        model=R("model"),
    output:
        plan=R("plan"),
        trajectory=R("trajectory"),
        grid=R("grid"),
        methods=R("methods"),
    log:
        **stage_log("plan"),
    benchmark:
        R("benchmark", stage="plan")
    params:
        wm=WM,
        out=lambda w, output: os.path.dirname(output.plan),
        settings=stage_settings("plan"),
        version=WAISTMODEL_VERSION,
    shell:
        "{params.wm} plan --model {input.model:q} --out {params.out:q}"
        " --settings {params.settings:q} --record {log.record:q} > {log.log:q} 2>&1"
