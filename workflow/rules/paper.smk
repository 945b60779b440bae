# The paper's reproducible numbers beside ours: Tables 1-2 decisions and the §3.3/§4.1 optimum.


rule paper:
    input:
        table1="config/paper/table1_x.csv",
        table2="config/paper/table2_y.csv",
    output:
        comparison="results/paper/comparison.csv",
        tables="results/paper/tables.csv",
        report=report(
            R("paper"),
            caption="../report/paper.rst",
            category="Paper",
        ),
    log:
        "results/logs/paper.log",
    benchmark:
        "results/benchmarks/paper.tsv"
    params:
        wm=WM,
        version=WAISTMODEL_VERSION,
    shell:
        "{params.wm} paper --out results/paper --tables config/paper > {log} 2>&1"
