"""Pictures and the HTML report, drawn from a sweep directory; a study's picture from its
study.parquet (:mod:`feedload.viz.study`)."""
