"""Stage 8, report: pages people read, built from result files only (the subject report, the
cohort summary, the paper page) and the page builder they share (``waistmodel report``,
``waistmodel summary``)."""
