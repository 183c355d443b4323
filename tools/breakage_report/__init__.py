"""The report on a `dem study breakage` output folder (tools/report_breakage.py): study_files reads the
folder, statistics computes and judges, figures draws, markdown writes docs/reproduction.md."""
