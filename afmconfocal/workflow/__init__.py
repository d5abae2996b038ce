"""From a lab folder to a report: the batch, the pipeline and the report, with the analysis cache.

- :mod:`.batch`: every instrument file of a folder analysed once, into ``curves.csv`` and plots;
- :mod:`.pipeline`: a pipeline file's steps (batch, Prony fit, confocal, simulations, report)
  passed in memory;
- :mod:`.report`: the HTML report that sets measured against simulated curves;
- :mod:`.cache`: analysis results kept by file content, so that a rerun redoes nothing unchanged.

The submodules are imported on use: ``from afmconfocal.workflow.batch import run_batch``.
"""
