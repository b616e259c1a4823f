"""The benchmark harness: tasks and executors (``runner``), the OMPL baseline (``rrtconnect``), the report
files (``report``) and the per-iteration cost floor (``floor``). The command is ``workbench bench``."""
