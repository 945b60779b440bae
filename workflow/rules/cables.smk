# Stage 7: the cable schedule of the four-cable robot, checked against every limit before it is
# written (docs: Method). The robot file is checked against its schema when the workflow starts.


rule cables:
    input:
        plan=R("plan"),
        robot=config["robot"],
    output:
        cables=R("cables"),
        summary=R("cables_summary"),
    log:
        **stage_log("cables"),
    benchmark:
        R("benchmark", stage="cables")
    params:
        wm=WM,
        plan_dir=lambda w, input: os.path.dirname(input.plan),
        settings=stage_settings("cables"),
        version=WAISTMODEL_VERSION,
    shell:
        "{params.wm} cables {params.plan_dir:q} --robot {input.robot:q} --out {output.cables:q}"
        " --settings {params.settings:q} --record {log.record:q} > {log.log:q} 2>&1"
