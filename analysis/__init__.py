"""Analysis of retrieved wavefront errors: metrics, comparisons and reports."""
