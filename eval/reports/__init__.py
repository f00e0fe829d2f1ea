"""Every report the project writes, in one place: the renderer (``render``: Markdown and
self-contained HTML from one list of blocks, and the one Markdown table row), the evaluation's
report (``evaluation``), ``BENCHMARK.md`` (``benchmark``) and the README's headline table with
the model cards (``publish``, ``python -m eval.reports.publish``)."""
