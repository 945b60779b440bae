"""The paper re-run (``waistmodel paper``): its reproducible tables and numbers beside ours
(:mod:`~waistmodel.paper.rerun`) and the page that shows them (:mod:`~waistmodel.paper.page`)."""
