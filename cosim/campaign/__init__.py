"""Campaigns: many seeded runs of one scenario on Dask (docs/campaigns.md).

runset     the runs a campaign asks for (cases x seeds x varied values) and their run_ids
pool       FMU instances kept per worker process and reset between runs
execute    one run on a worker (`run_one`) and the client loop over a Dask cluster
manifest   DIR/manifest.csv: one row per run, resumable
progress   the progress line
stats      mean, std, bootstrap intervals, paired differences of a manifest
report     `cosim report DIR`: report.md and a box plot per metric
"""
